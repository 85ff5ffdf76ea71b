//! The import rules of `ARCHITECTURE.md`, checked on the source tree so that
//! the picture there cannot drift from the code:
//!
//! * each top-level module of the crate imports only the ones its layer may
//!   use (the table [`LAYERS`]);
//! * inside every folder the modules import each other without a circle, so
//!   that each folder reads top-down. (A module's imports of its own
//!   folder's `mod.rs`, which defines the type it adds methods to, do not
//!   count.)
//!
//! A module's imports are the `crate::`, `super::` and `self::` paths in its
//! code, in `use` items and inline, outside its `#[cfg(test)]` items: tests
//! may use whatever they test with.

use std::collections::{BTreeMap, BTreeSet};
use std::fs;
use std::path::{Path, PathBuf};

/// What each top-level module of `src/` may import (besides itself).
const LAYERS: &[(&str, &[&str])] = &[
    ("fmi2", &["instance"]),
    ("instance", &["model", "variables", "description"]),
    ("description", &["model", "variables"]),
    ("dp", &["model", "variables"]),
    ("variables", &["model"]),
    ("model", &[]),
];

/// A module path below the crate root, e.g. `["model", "control", "grid"]`.
type ModulePath = Vec<String>;

/// Every module of the crate rooted at `src` (the root itself is `[]`), with
/// the source text of its file.
fn modules(src: &Path) -> BTreeMap<ModulePath, String> {
    let mut found = BTreeMap::new();
    let mut pending = vec![src.to_path_buf()];
    while let Some(dir) = pending.pop() {
        for entry in fs::read_dir(&dir).expect("source folder") {
            let path = entry.expect("folder entry").path();
            if path.is_dir() {
                pending.push(path);
            } else if path.extension().is_some_and(|e| e == "rs") {
                let text = fs::read_to_string(&path).expect("source file");
                found.insert(module_path(src, &path), text);
            }
        }
    }
    found
}

fn module_path(src: &Path, file: &Path) -> ModulePath {
    let relative: PathBuf = file
        .strip_prefix(src)
        .expect("inside src")
        .with_extension("");
    let mut parts: ModulePath = relative
        .iter()
        .map(|p| p.to_string_lossy().into_owned())
        .collect();
    if matches!(
        parts.last().map(String::as_str),
        Some("mod" | "lib" | "main")
    ) {
        parts.pop();
    }
    parts
}

/// The text of a module without comments and without its `#[cfg(test)]`
/// items, and the names of the child modules declared under
/// `#[cfg(test)]` (whole files of tests).
fn code(text: &str) -> (String, Vec<String>) {
    let uncommented: String = text
        .lines()
        .map(|line| match line.find("//") {
            Some(at) => &line[..at],
            None => line,
        })
        .collect::<Vec<_>>()
        .join("\n");
    let mut kept = String::new();
    let mut test_modules = Vec::new();
    let mut rest = uncommented.as_str();
    while let Some(at) = rest.find("#[cfg(test)]") {
        kept.push_str(&rest[..at]);
        let item = &rest[at + "#[cfg(test)]".len()..];
        let (semicolon, brace) = (item.find(';'), item.find('{'));
        let end = match (semicolon, brace) {
            (Some(s), b) if b.is_none_or(|b| s < b) => {
                let declaration = item[..s].trim();
                if let Some(name) = declaration
                    .rsplit(' ')
                    .next()
                    .filter(|_| declaration.contains("mod "))
                {
                    test_modules.push(name.to_string());
                }
                s + 1
            }
            (_, Some(b)) => matching_brace(item, b) + 1,
            _ => item.len(),
        };
        rest = &item[end.min(item.len())..];
    }
    kept.push_str(rest);
    (kept, test_modules)
}

/// The index of the `}` that closes the `{` at `open`.
fn matching_brace(text: &str, open: usize) -> usize {
    let mut depth = 0;
    for (i, c) in text[open..].char_indices() {
        match c {
            '{' => depth += 1,
            '}' => {
                depth -= 1;
                if depth == 0 {
                    return open + i;
                }
            }
            _ => {}
        }
    }
    text.len()
}

/// The paths of the `use` item text `tree` (without `use` and `;`), with
/// groups expanded: `crate::a::{b, c::{d, e}}` gives `crate::a::b`,
/// `crate::a::c::d` and `crate::a::c::e`.
fn expand_use_tree(tree: &str) -> Vec<String> {
    let tree: String = tree.split_whitespace().collect::<Vec<_>>().join(" ");
    let Some(open) = tree.find('{') else {
        let path = tree.split(" as ").next().unwrap_or("").trim();
        return vec![path.trim_end_matches("::").to_string()];
    };
    let prefix = tree[..open].trim();
    let inner = &tree[open + 1..tree.rfind('}').expect("a closed group")];
    let mut items = Vec::new();
    let (mut depth, mut item_start) = (0, 0);
    for (i, c) in inner.char_indices() {
        match c {
            '{' => depth += 1,
            '}' => depth -= 1,
            ',' if depth == 0 => {
                items.push(&inner[item_start..i]);
                item_start = i + 1;
            }
            _ => {}
        }
    }
    items.push(&inner[item_start..]);
    items
        .into_iter()
        .map(str::trim)
        .filter(|item| !item.is_empty())
        .flat_map(|item| {
            expand_use_tree(item)
                .into_iter()
                .map(|path| match path.as_str() {
                    "self" => prefix.trim_end_matches("::").to_string(),
                    _ => format!("{prefix}{path}"),
                })
                .collect::<Vec<_>>()
        })
        .collect()
}

/// The `crate::`, `super::` and `self::` paths a module's code names: those
/// of its `use` items (groups expanded) and those written inline.
fn named_paths(code: &str) -> Vec<String> {
    let mut paths = Vec::new();
    let mut rest = String::new();
    let mut text = code;
    while let Some(at) = find_use(text) {
        rest.push_str(&text[..at]);
        let end = text[at..].find(';').map_or(text.len(), |e| at + e);
        paths.extend(expand_use_tree(&text[at + "use ".len()..end]));
        text = &text[(end + 1).min(text.len())..];
    }
    rest.push_str(text);
    let bytes = rest.as_bytes();
    for start in ["crate::", "super::", "self::"] {
        let mut from = 0;
        while let Some(found) = rest[from..].find(start) {
            let at = from + found;
            from = at + start.len();
            let inside_a_path = at > 0
                && (bytes[at - 1].is_ascii_alphanumeric() || matches!(bytes[at - 1], b'_' | b':'));
            if !inside_a_path {
                let path: String = rest[at..]
                    .chars()
                    .take_while(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | ':'))
                    .collect();
                paths.push(path);
            }
        }
    }
    paths
}

/// Where the next `use` item starts in `text`.
fn find_use(text: &str) -> Option<usize> {
    let bytes = text.as_bytes();
    let mut from = 0;
    while let Some(found) = text[from..].find("use ") {
        let at = from + found;
        from = at + 4;
        let starts_word =
            at == 0 || !(bytes[at - 1].is_ascii_alphanumeric() || bytes[at - 1] == b'_');
        if starts_word {
            return Some(at);
        }
    }
    None
}

/// `path` as written in `module`, as segments below the crate root; `None`
/// for a path that starts elsewhere (another crate, a name in scope).
fn resolve(module: &ModulePath, path: &str) -> Option<ModulePath> {
    let mut segments = path.split("::").filter(|s| !s.is_empty() && *s != "*");
    let mut base = match segments.next()? {
        "crate" => ModulePath::new(),
        "self" => module.clone(),
        "super" => module[..module.len().checked_sub(1)?].to_vec(),
        _ => return None,
    };
    let mut segments = segments.peekable();
    while segments.peek() == Some(&"super") {
        segments.next();
        base.pop();
    }
    base.extend(segments.map(str::to_string));
    Some(base)
}

/// The longest prefix of `path` that is a module of the crate.
fn owning_module<'a>(
    modules: &'a BTreeMap<ModulePath, String>,
    path: &[String],
) -> Option<&'a ModulePath> {
    (0..=path.len())
        .rev()
        .find_map(|n| modules.get_key_value(&path[..n]).map(|(k, _)| k))
}

/// Module-to-module imports, each edge once.
fn imports(modules: &BTreeMap<ModulePath, String>) -> BTreeSet<(ModulePath, ModulePath)> {
    let parsed: BTreeMap<&ModulePath, (String, Vec<String>)> =
        modules.iter().map(|(m, text)| (m, code(text))).collect();
    let test_only = |module: &ModulePath| {
        (1..=module.len()).any(|n| {
            let (parent, child) = (&module[..n - 1], &module[n - 1]);
            parsed
                .get(&parent.to_vec())
                .is_some_and(|(_, tests)| tests.contains(child))
        })
    };
    let mut edges = BTreeSet::new();
    for (module, (code, _)) in &parsed {
        if test_only(module) {
            continue;
        }
        for path in named_paths(code) {
            let Some(path) = resolve(module, &path) else {
                continue;
            };
            if let Some(target) = owning_module(modules, &path) {
                if target != *module {
                    edges.insert(((*module).clone(), target.clone()));
                }
            }
        }
    }
    edges
}

/// For an import `from -> to`, the folder both sit in and the two children
/// of that folder they belong to; `None` for an import between a folder's
/// module and a module inside it.
fn sibling_edge(from: &ModulePath, to: &ModulePath) -> Option<(ModulePath, String, String)> {
    let common = from.iter().zip(to).take_while(|(a, b)| a == b).count();
    let folder = from[..common].to_vec();
    match (from.get(common), to.get(common)) {
        (Some(a), Some(b)) => Some((folder, a.clone(), b.clone())),
        _ => None,
    }
}

fn source_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("src")
}

/// The source folders of the crates whose folders must read top-down.
const CRATES: &[&str] = &["src", "fmu-build/src"];

/// A circle in `graph`, if there is one: the modules along it.
fn find_circle(graph: &BTreeMap<String, BTreeSet<String>>) -> Option<Vec<String>> {
    fn visit(
        node: &str,
        graph: &BTreeMap<String, BTreeSet<String>>,
        on_path: &mut Vec<String>,
        done: &mut BTreeSet<String>,
    ) -> Option<Vec<String>> {
        if let Some(at) = on_path.iter().position(|n| n == node) {
            let mut circle = on_path[at..].to_vec();
            circle.push(node.to_string());
            return Some(circle);
        }
        if done.contains(node) {
            return None;
        }
        on_path.push(node.to_string());
        for next in graph.get(node).into_iter().flatten() {
            if let Some(circle) = visit(next, graph, on_path, done) {
                return Some(circle);
            }
        }
        on_path.pop();
        done.insert(node.to_string());
        None
    }
    let mut done = BTreeSet::new();
    graph
        .keys()
        .find_map(|node| visit(node, graph, &mut Vec::new(), &mut done))
}

struct Tree {
    modules: BTreeMap<ModulePath, String>,
    edges: BTreeSet<(ModulePath, ModulePath)>,
}

impl Tree {
    fn read(src: &Path) -> Tree {
        let modules = modules(src);
        assert!(modules.len() > 10, "no sources found in {}", src.display());
        let edges = imports(&modules);
        Tree { modules, edges }
    }

    /// The imports between the children of every folder.
    fn sibling_graphs(&self) -> BTreeMap<ModulePath, BTreeMap<String, BTreeSet<String>>> {
        let mut graphs: BTreeMap<ModulePath, BTreeMap<String, BTreeSet<String>>> = BTreeMap::new();
        for (from, to) in &self.edges {
            if let Some((folder, a, b)) = sibling_edge(from, to) {
                graphs
                    .entry(folder)
                    .or_default()
                    .entry(a)
                    .or_default()
                    .insert(b);
            }
        }
        graphs
    }
}

fn name(path: &ModulePath) -> String {
    if path.is_empty() {
        "crate".to_string()
    } else {
        format!("crate::{}", path.join("::"))
    }
}

#[test]
fn no_folder_has_an_import_circle() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let circles: Vec<String> = CRATES
        .iter()
        .flat_map(|src| {
            let tree = Tree::read(&root.join(src));
            tree.sibling_graphs()
                .iter()
                .filter_map(|(folder, graph)| {
                    find_circle(graph)
                        .map(|c| format!("{src}: in {}: {}", name(folder), c.join(" -> ")))
                })
                .collect::<Vec<_>>()
        })
        .collect();
    assert!(
        circles.is_empty(),
        "import circles:\n{}",
        circles.join("\n")
    );
}

#[test]
fn each_layer_imports_only_what_it_may() {
    let tree = Tree::read(&source_root());
    let allowed: BTreeMap<&str, &[&str]> = LAYERS.iter().copied().collect();
    let top_level: BTreeSet<&str> = tree
        .modules
        .keys()
        .filter_map(|m| m.first().map(String::as_str))
        .collect();
    for module in &top_level {
        assert!(
            allowed.contains_key(module),
            "crate::{module} is missing from LAYERS (and from ARCHITECTURE.md)"
        );
    }
    let mut broken = Vec::new();
    for (from, to) in &tree.edges {
        let (Some(a), Some(b)) = (from.first(), to.first()) else {
            continue;
        };
        if a != b && !allowed[a.as_str()].contains(&b.as_str()) {
            broken.push(format!("{} imports {}", name(from), name(to)));
        }
    }
    assert!(
        broken.is_empty(),
        "imports across layers:\n{}",
        broken.join("\n")
    );
}

/// The checker itself, on a made-up tree.
#[test]
fn the_checker_finds_a_planted_circle() {
    let dir = tempfile::tempdir().unwrap();
    let src = dir.path();
    fs::create_dir(src.join("a")).unwrap();
    let files = [
        ("lib.rs", "pub mod a;\n"),
        ("a/mod.rs", "pub mod b;\npub mod c;\n"),
        ("a/b.rs", "use super::c::Thing;\n"),
        (
            "a/c.rs",
            "pub struct Thing;\nfn f() { crate::a::b::g(); }\n",
        ),
    ];
    for (file, text) in files {
        fs::write(src.join(file), text).unwrap();
    }
    for n in 0..10 {
        fs::write(src.join(format!("pad{n}.rs")), "").unwrap();
    }
    let tree = Tree::read(src);
    let graphs = tree.sibling_graphs();
    let circle = find_circle(&graphs[&vec!["a".to_string()]]).expect("the circle b -> c -> b");
    assert_eq!(circle.first(), circle.last());
    assert_eq!(circle.len(), 3);
}

/// Every `.rs` file of the project's Rust code, with its text.
fn rust_sources() -> Vec<(PathBuf, String)> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut files = Vec::new();
    let mut pending: Vec<PathBuf> = [
        "src",
        "tests",
        "benches",
        "examples",
        "fuzz/fuzz_targets",
        "fmu-build/src",
    ]
    .iter()
    .map(|d| root.join(d))
    .collect();
    while let Some(dir) = pending.pop() {
        let Ok(entries) = fs::read_dir(&dir) else {
            continue;
        };
        for entry in entries {
            let path = entry.expect("folder entry").path();
            if path.is_dir() {
                pending.push(path);
            } else if path.extension().is_some_and(|e| e == "rs") {
                let text = fs::read_to_string(&path).expect("source file");
                files.push((path, text));
            }
        }
    }
    files
}

/// Comments cite the project's own specification, `docs/model.md`, by the
/// title of a section, never a document outside the repository.
#[test]
fn comments_cite_the_specification_in_the_repository() {
    // Spelled in two pieces so that this file does not cite them itself.
    let outside = [concat!("design", " card"), concat!("PHHS", ".md")];
    let mut found = Vec::new();
    for (path, text) in rust_sources() {
        for (n, line) in text.lines().enumerate() {
            if outside
                .iter()
                .any(|o| line.to_lowercase().contains(&o.to_lowercase()))
            {
                found.push(format!("{}:{}: {}", path.display(), n + 1, line.trim()));
            }
        }
    }
    assert!(
        found.is_empty(),
        "citations of documents outside the repository:\n{}",
        found.join("\n")
    );
}

/// Each citation of the specification in a comment (the file name, a comma
/// and the section title in double quotes) names a section of it.
#[test]
fn citations_of_the_specification_name_its_sections() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let spec = fs::read_to_string(root.join("docs/model.md")).expect("docs/model.md");
    let titles: BTreeSet<&str> = spec
        .lines()
        .filter_map(|l| l.strip_prefix("## "))
        .map(str::trim)
        .collect();
    let marker = "docs/model.md, \"";
    let mut unknown = Vec::new();
    for (path, text) in rust_sources() {
        for (n, line) in text.lines().enumerate() {
            let mut rest = line;
            while let Some(at) = rest.find(marker) {
                rest = &rest[at + marker.len()..];
                let title = rest.split('"').next().unwrap_or("");
                if !titles.contains(title) {
                    unknown.push(format!("{}:{}: \"{title}\"", path.display(), n + 1));
                }
            }
        }
    }
    assert!(
        unknown.is_empty(),
        "citations of sections docs/model.md does not have:\n{}",
        unknown.join("\n")
    );
}
