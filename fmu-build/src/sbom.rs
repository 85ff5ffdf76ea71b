//! The CycloneDX 1.5 SBOM of a release: the FMU as the described component,
//! every crate compiled into its libraries (from `cargo metadata`, with the
//! SHA-256 of each crate archive from `Cargo.lock`) and the Rust standard
//! library, with the dependency graph. No time stamp, and a serial number
//! derived from the FMU's hash, so the same FMU gives the same file.

use std::collections::BTreeMap;

use serde_json::{json, Value};

use crate::licenses::Crate;

/// What the SBOM says about the FMU itself.
pub struct Subject<'a> {
    pub version: &'a str,
    pub fmu_file: &'a str,
    pub fmu_sha256: &'a str,
    pub rust_version: &'a str,
}

/// `name@version` -> checksum of every registry package in `Cargo.lock`.
pub fn lock_checksums(lock: &str) -> BTreeMap<String, String> {
    let mut checksums = BTreeMap::new();
    for block in lock.split("[[package]]").skip(1) {
        let field = |key: &str| {
            block.lines().find_map(|line| {
                let (k, v) = line.split_once('=')?;
                (k.trim() == key).then(|| v.trim().trim_matches('"').to_string())
            })
        };
        if let (Some(name), Some(version), Some(checksum)) =
            (field("name"), field("version"), field("checksum"))
        {
            checksums.insert(format!("{name}@{version}"), checksum);
        }
    }
    checksums
}

fn purl(name: &str, version: &str) -> String {
    format!("pkg:cargo/{name}@{version}")
}

fn licenses(expression: &str) -> Value {
    if expression.starts_with("see ") || expression == "unspecified" {
        json!([{ "license": { "name": expression } }])
    } else {
        json!([{ "expression": expression }])
    }
}

/// A UUID (version 8, RFC 9562) from the first bytes of a hex digest.
fn serial_number(sha256_hex: &str) -> String {
    let hex: Vec<char> = sha256_hex
        .chars()
        .chain(std::iter::repeat('0'))
        .take(32)
        .collect();
    let mut digits: String = hex.into_iter().collect();
    digits.replace_range(12..13, "8");
    let variant = u8::from_str_radix(&digits[16..17], 16).unwrap_or(0) & 0x3 | 0x8;
    digits.replace_range(16..17, &format!("{variant:x}"));
    format!(
        "urn:uuid:{}-{}-{}-{}-{}",
        &digits[0..8],
        &digits[8..12],
        &digits[12..16],
        &digits[16..20],
        &digits[20..32]
    )
}

/// The SBOM of the FMU `subject` whose libraries hold `crates`.
pub fn cyclonedx(
    subject: &Subject,
    crates: &[Crate],
    checksums: &BTreeMap<String, String>,
) -> Value {
    let root_ref = "phhs-fmu";
    let rust_ref = format!("rust-std@{}", subject.rust_version);
    let is_root = |c: &&Crate| c.name == "phhs" && c.source.is_none();
    let mut components: Vec<Value> = crates
        .iter()
        .filter(|c| !is_root(c))
        .map(|c| {
            let key = format!("{}@{}", c.name, c.version);
            let mut component = json!({
                "type": "library",
                "bom-ref": purl(&c.name, &c.version),
                "name": c.name,
                "version": c.version,
                "purl": purl(&c.name, &c.version),
                "licenses": licenses(&c.license),
            });
            if let Some(checksum) = checksums.get(&key) {
                component["hashes"] = json!([{ "alg": "SHA-256", "content": checksum }]);
            }
            component
        })
        .collect();
    components.push(json!({
        "type": "library",
        "bom-ref": rust_ref,
        "name": "Rust standard library",
        "version": subject.rust_version,
        "licenses": licenses("MIT OR Apache-2.0"),
    }));
    let reference = |dependency: &str| {
        let (name, version) = dependency.split_once('@').unwrap_or((dependency, ""));
        if crates.iter().any(|c| is_root(&c) && c.name == name) {
            root_ref.to_string()
        } else {
            purl(name, version)
        }
    };
    let mut dependencies: Vec<Value> = crates
        .iter()
        .map(|c| {
            let own = if is_root(&c) {
                root_ref.to_string()
            } else {
                purl(&c.name, &c.version)
            };
            let mut depends_on: Vec<String> = c.dependencies.iter().map(|d| reference(d)).collect();
            if is_root(&c) {
                depends_on.push(rust_ref.clone());
            }
            json!({ "ref": own, "dependsOn": depends_on })
        })
        .collect();
    dependencies.push(json!({ "ref": rust_ref, "dependsOn": [] }));
    json!({
        "bomFormat": "CycloneDX",
        "specVersion": "1.5",
        "serialNumber": serial_number(subject.fmu_sha256),
        "version": 1,
        "metadata": {
            "tools": { "components": [{
                "type": "application",
                "name": "fmu-build",
                "version": env!("CARGO_PKG_VERSION"),
            }]},
            "component": {
                "type": "library",
                "bom-ref": root_ref,
                "name": "phhs",
                "version": subject.version,
                "description": "FMI 2.0 Co-Simulation FMU of a parallel hydraulic hybrid system",
                "licenses": licenses("MIT OR Apache-2.0"),
                "hashes": [{ "alg": "SHA-256", "content": subject.fmu_sha256 }],
                "properties": [{ "name": "file", "value": subject.fmu_file }],
            },
        },
        "components": components,
        "dependencies": dependencies,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::PathBuf;

    fn krate(name: &str, version: &str, source: Option<&str>, deps: &[&str]) -> Crate {
        Crate {
            name: name.into(),
            version: version.into(),
            license: "MIT OR Apache-2.0".into(),
            dir: PathBuf::new(),
            license_file: None,
            source: source.map(str::to_string),
            dependencies: deps.iter().map(|d| d.to_string()).collect(),
        }
    }

    #[test]
    fn checksums_come_from_the_lock_file() {
        let lock = "version = 4\n\n[[package]]\nname = \"sha2\"\nversion = \"0.10.9\"\nsource = \"registry+x\"\nchecksum = \"abc\"\n\n[[package]]\nname = \"phhs\"\nversion = \"0.1.0\"\n";
        let sums = lock_checksums(lock);
        assert_eq!(sums.len(), 1);
        assert_eq!(sums["sha2@0.10.9"], "abc");
    }

    #[test]
    fn the_sbom_lists_the_crates_their_hashes_and_the_graph() {
        let crates = [
            krate("digest", "0.10.7", Some("registry+x"), &[]),
            krate("phhs", "0.1.0", None, &["sha2@0.10.9"]),
            krate("sha2", "0.10.9", Some("registry+x"), &["digest@0.10.7"]),
        ];
        let sums = BTreeMap::from([("sha2@0.10.9".to_string(), "abc".to_string())]);
        let subject = Subject {
            version: "0.1.0",
            fmu_file: "phhs-0.1.0.fmu",
            fmu_sha256: "1f9b1baf4807a7c72d29fb7a4c8b6617a5214bbb609a4f0947b94dddc4a9e71d",
            rust_version: "1.95.0",
        };
        let bom = cyclonedx(&subject, &crates, &sums);
        assert_eq!(bom["bomFormat"], "CycloneDX");
        assert_eq!(bom["specVersion"], "1.5");
        assert_eq!(
            bom["serialNumber"],
            "urn:uuid:1f9b1baf-4807-87c7-ad29-fb7a4c8b6617"
        );
        assert_eq!(bom["metadata"]["component"]["name"], "phhs");
        let components = bom["components"].as_array().unwrap();
        assert_eq!(components.len(), 3);
        assert_eq!(components[1]["purl"], "pkg:cargo/sha2@0.10.9");
        assert_eq!(components[1]["hashes"][0]["content"], "abc");
        assert_eq!(
            components[1]["licenses"][0]["expression"],
            "MIT OR Apache-2.0"
        );
        assert!(components[0].get("hashes").is_none());
        let graph = bom["dependencies"].as_array().unwrap();
        let root = graph.iter().find(|d| d["ref"] == "phhs-fmu").unwrap();
        assert_eq!(
            root["dependsOn"],
            json!(["pkg:cargo/sha2@0.10.9", "rust-std@1.95.0"])
        );
        // The same inputs give the same text.
        assert_eq!(
            bom.to_string(),
            cyclonedx(&subject, &crates, &sums).to_string()
        );
    }
}
