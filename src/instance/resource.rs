//! `fmuResourceLocation`: the URI of the unpacked `resources` folder, decoded
//! to a path.
//!
//! Importers send it in several spellings: `file:///abs/path`,
//! `file://localhost/abs/path`, `file:/abs/path`, percent-encoded or not
//! (spaces, `%`, braces, non-ASCII UTF-8), with or without a trailing slash,
//! and a few send a bare absolute path. On Windows they add drive letters
//! (`file:///C:/dir`, the old `file:///C|/dir`, the malformed
//! `file://C:/dir`), UNC shares (`file://server/share/dir`, also as
//! `file:////server/share/dir`) and backslashes (`file:///C:\dir`,
//! `C:\dir`, `\\server\share`). All of them are accepted. A `%` that is not
//! followed by two hexadecimal digits is kept as it is, since some
//! importers do not encode `%` at all.
//!
//! The decoding is plain string logic for either path style, so the Windows
//! rules are tested on every host; [`resource_path`] applies the host's.

use std::path::PathBuf;

/// How the host spells paths.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PathStyle {
    /// `/` separators; no drives, no UNC; a backslash is a file-name character.
    Posix,
    /// `\` separators (`/` accepted on input), drive letters and UNC shares.
    Windows,
}

impl PathStyle {
    /// The style of the platform the FMU is built for.
    pub const HOST: PathStyle = if cfg!(windows) {
        PathStyle::Windows
    } else {
        PathStyle::Posix
    };
}

/// Decodes a resource location to the folder it names, in the host's style.
pub fn resource_path(location: &str) -> Result<PathBuf, String> {
    decode(location, PathStyle::HOST).map(PathBuf::from)
}

/// Decodes a resource location to a path in `style`.
pub fn decode(location: &str, style: PathStyle) -> Result<String, String> {
    let target = match strip_file_scheme(location) {
        Some(rest) => {
            let rest = with_slashes(rest, style);
            uri_target(&rest, location)?
        }
        None => bare_target(location, style)?,
    };
    match (target, style) {
        (Target::Local(path), PathStyle::Posix) if path.starts_with('/') => {
            Ok(trim_trailing(path, "/"))
        }
        (Target::Local(_), PathStyle::Posix) => Err(format!(
            "resource location \"{location}\" does not name an absolute path"
        )),
        (Target::Local(path), PathStyle::Windows) => windows_local(&path, location),
        (Target::Share { host, path }, PathStyle::Windows) => {
            Ok(trim_trailing(format!(r"\\{host}{}", path.replace('/', r"\")), r"\"))
        }
        (Target::Share { host, .. }, PathStyle::Posix) => Err(format!(
            "resource location \"{location}\" names the remote host \"{host}\" (a UNC share, which only Windows opens); only local file URIs are supported"
        )),
    }
}

/// What a location names: a path on this machine or a path on a share.
#[derive(Debug, PartialEq, Eq)]
enum Target {
    Local(String),
    Share { host: String, path: String },
}

/// The part after `file:`, case-insensitive in the scheme.
fn strip_file_scheme(location: &str) -> Option<&str> {
    let scheme = location.get(..5)?;
    scheme.eq_ignore_ascii_case("file:").then(|| &location[5..])
}

/// Windows importers write backslashes where a URI has slashes.
fn with_slashes(text: &str, style: PathStyle) -> String {
    match style {
        PathStyle::Windows => text.replace('\\', "/"),
        PathStyle::Posix => text.to_string(),
    }
}

/// The target of a `file:` URI's scheme-specific part `rest`: `///p`,
/// `//localhost/p` and `/p` give the local `/p`; `//host/p` and `////host/p`
/// a share; `//C:/p` (a drive where the host belongs) the local `/C:/p`.
fn uri_target(rest: &str, location: &str) -> Result<Target, String> {
    let Some(after_slashes) = rest.strip_prefix("//") else {
        return decoded(rest).map(Target::Local);
    };
    let host_end = after_slashes.find('/').unwrap_or(after_slashes.len());
    let (host, path) = after_slashes.split_at(host_end);
    if host.is_empty() || host.eq_ignore_ascii_case("localhost") {
        let path = decoded(path)?;
        return Ok(match path.strip_prefix("//") {
            Some(unc) => share(unc),
            None => Target::Local(path),
        });
    }
    if drive_letter(host).is_some() {
        return decoded(&format!("/{host}{path}")).map(Target::Local);
    }
    if host.contains('%') || host.contains(' ') {
        return Err(format!(
            "resource location \"{location}\" has an invalid host \"{host}\""
        ));
    }
    Ok(Target::Share {
        host: host.to_string(),
        path: decoded(path)?,
    })
}

/// `server/share/p` as a share target.
fn share(unc: &str) -> Target {
    let host_end = unc.find('/').unwrap_or(unc.len());
    Target::Share {
        host: unc[..host_end].to_string(),
        path: unc[host_end..].to_string(),
    }
}

/// A location without a scheme: an absolute path, taken literally.
fn bare_target(location: &str, style: PathStyle) -> Result<Target, String> {
    let not_absolute = || {
        format!(
            "resource location \"{location}\" is not a file URI (file:///...) or an absolute path"
        )
    };
    match style {
        PathStyle::Posix if location.starts_with('/') => Ok(Target::Local(location.to_string())),
        PathStyle::Posix => Err(not_absolute()),
        PathStyle::Windows => {
            let path = with_slashes(location, style);
            if let Some(unc) = path.strip_prefix("//") {
                Ok(share(unc))
            } else if drive_letter(&path).is_some() && path[2..].starts_with('/') {
                Ok(Target::Local(path))
            } else {
                Err(not_absolute())
            }
        }
    }
}

/// The drive letter of `C:` or `C|` at the start of `text`.
fn drive_letter(text: &str) -> Option<char> {
    let bytes = text.as_bytes();
    let is_drive = bytes.len() >= 2
        && bytes[0].is_ascii_alphabetic()
        && (bytes[1] == b':' || bytes[1] == b'|')
        && (bytes.len() == 2 || bytes[2] == b'/');
    is_drive.then(|| char::from(bytes[0]))
}

/// A local path in Windows spelling: `/C:/dir` and `C|/dir` become
/// `C:\dir`; a path without a drive stays rooted on the current drive.
fn windows_local(path: &str, location: &str) -> Result<String, String> {
    let without_root = path.strip_prefix('/').unwrap_or(path);
    let spelled = match drive_letter(without_root) {
        Some(letter) => format!("{letter}:{}", &without_root[2..]),
        None if path.starts_with('/') => path.to_string(),
        None => {
            return Err(format!(
                "resource location \"{location}\" is not an absolute Windows path"
            ))
        }
    };
    let mut spelled = spelled.replace('/', r"\");
    if spelled.len() == 2 {
        spelled.push('\\');
    }
    Ok(trim_trailing(spelled, r"\"))
}

/// Drops trailing separators, but not the one of a root (`/`, `C:\`).
fn trim_trailing(mut path: String, separator: &str) -> String {
    let root_len = if path.as_bytes().get(1) == Some(&b':') {
        3
    } else {
        1
    };
    while path.len() > root_len && path.ends_with(separator) {
        path.truncate(path.len() - separator.len());
    }
    path
}

fn hex_value(byte: u8) -> Option<u8> {
    match byte {
        b'0'..=b'9' => Some(byte - b'0'),
        b'a'..=b'f' => Some(byte - b'a' + 10),
        b'A'..=b'F' => Some(byte - b'A' + 10),
        _ => None,
    }
}

/// The byte encoded as `%XY` at `bytes[i..]`, if there is one.
fn escaped_byte(bytes: &[u8], i: usize) -> Option<u8> {
    if bytes[i] != b'%' {
        return None;
    }
    let high = hex_value(*bytes.get(i + 1)?)?;
    let low = hex_value(*bytes.get(i + 2)?)?;
    Some(high << 4 | low)
}

fn percent_decode(text: &str) -> Vec<u8> {
    let bytes = text.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        match escaped_byte(bytes, i) {
            Some(byte) => {
                out.push(byte);
                i += 3;
            }
            None => {
                out.push(bytes[i]);
                i += 1;
            }
        }
    }
    out
}

/// The percent-decoded URI path, which must be UTF-8.
fn decoded(path: &str) -> Result<String, String> {
    String::from_utf8(percent_decode(path)).map_err(|e| {
        format!(
            "resource location decodes to bytes that are not UTF-8: {:?}",
            String::from_utf8_lossy(e.as_bytes())
        )
    })
}

#[cfg(test)]
mod tests {
    use super::PathStyle::{Posix, Windows};
    use super::*;

    fn decoded_in(style: PathStyle, location: &str) -> String {
        decode(location, style).unwrap_or_else(|e| panic!("{location}: {e}"))
    }

    fn posix(location: &str) -> String {
        decoded_in(Posix, location)
    }

    fn windows(location: &str) -> String {
        decoded_in(Windows, location)
    }

    #[test]
    fn every_file_uri_spelling_gives_the_same_path() {
        for location in [
            "file:///tmp/fmu/resources",
            "file:///tmp/fmu/resources/",
            "file://localhost/tmp/fmu/resources",
            "file://LOCALHOST/tmp/fmu/resources/",
            "file:/tmp/fmu/resources",
            "file:/tmp/fmu/resources/",
            "FILE:///tmp/fmu/resources",
            "file:///tmp/fmu/%72esources",
            "/tmp/fmu/resources",
            "/tmp/fmu/resources/",
        ] {
            assert_eq!(posix(location), "/tmp/fmu/resources", "{location}");
        }
    }

    #[test]
    fn the_host_style_decides_resource_path() {
        let path = resource_path("file:///C:/fmu/resources").unwrap();
        let expected = if cfg!(windows) {
            r"C:\fmu\resources"
        } else {
            "/C:/fmu/resources"
        };
        assert_eq!(path, PathBuf::from(expected));
    }

    #[test]
    fn percent_encoding_is_decoded() {
        assert_eq!(
            posix("file:///tmp/my%20dir/100%25/%7Bguid%7D/resources/"),
            "/tmp/my dir/100%/{guid}/resources"
        );
        assert_eq!(
            posix("file:///tmp/caf%C3%A9/%E6%97%A5%E6%9C%AC/resources"),
            "/tmp/café/日本/resources"
        );
        assert_eq!(
            posix("file:///tmp/Caf%c3%a9/resources"),
            "/tmp/Café/resources"
        );
        assert_eq!(
            windows("file:///C:/Users/J%C3%BCrgen/My%20FMUs/resources/"),
            r"C:\Users\Jürgen\My FMUs\resources"
        );
    }

    #[test]
    fn unencoded_characters_are_kept() {
        assert_eq!(
            posix("file:///tmp/my dir/{x}/café/50%/resources"),
            "/tmp/my dir/{x}/café/50%/resources"
        );
        assert_eq!(posix("file:///tmp/a%2"), "/tmp/a%2");
        assert_eq!(posix("file:///tmp/a%zz"), "/tmp/a%zz");
        assert_eq!(
            windows("file:///C:/Program Files/x/50%"),
            r"C:\Program Files\x\50%"
        );
    }

    #[test]
    fn bare_paths_are_literal() {
        assert_eq!(posix("/tmp/100%25"), "/tmp/100%25");
        assert_eq!(windows(r"C:\tmp\100%25\"), r"C:\tmp\100%25");
    }

    #[test]
    fn root_stays_root() {
        assert_eq!(posix("file:///"), "/");
        assert_eq!(windows("file:///C:/"), r"C:\");
        assert_eq!(windows("file:///C:"), r"C:\");
    }

    #[test]
    fn drive_letters_in_every_spelling() {
        for location in [
            "file:///C:/fmu/resources",
            "file:///C:/fmu/resources/",
            "file://localhost/C:/fmu/resources",
            "file:/C:/fmu/resources",
            "file:///C|/fmu/resources",
            "file://C:/fmu/resources",
            "file:C:/fmu/resources",
            r"file:///C:\fmu\resources\",
            r"file:///C:/fmu\resources",
            r"C:\fmu\resources",
            "C:/fmu/resources/",
        ] {
            assert_eq!(windows(location), r"C:\fmu\resources", "{location}");
        }
        assert_eq!(windows("file:///d:/x"), r"d:\x");
    }

    #[test]
    fn unc_shares_on_windows() {
        for location in [
            "file://server/share/fmu/resources",
            "file://server/share/fmu/resources/",
            "file:////server/share/fmu/resources",
            "file://localhost//server/share/fmu/resources",
            r"file://server\share\fmu\resources",
            r"\\server\share\fmu\resources",
            "//server/share/fmu/resources",
        ] {
            assert_eq!(
                windows(location),
                r"\\server\share\fmu\resources",
                "{location}"
            );
        }
        assert_eq!(
            windows("file://fileserver.example.com/my%20share/a%23b"),
            r"\\fileserver.example.com\my share\a#b"
        );
    }

    #[test]
    fn backslashes_are_separators_only_on_windows() {
        assert_eq!(posix(r"file:///tmp/a\b/resources"), r"/tmp/a\b/resources");
        assert_eq!(windows(r"file:///C:/a\b/resources"), r"C:\a\b\resources");
        assert_eq!(windows("file:///C:/a%5Cb"), r"C:\a\b");
    }

    #[test]
    fn drive_paths_stay_plain_paths_on_posix() {
        assert_eq!(posix("file:///C:/fmu/resources"), "/C:/fmu/resources");
    }

    #[test]
    fn remote_hosts_and_other_schemes_are_refused() {
        let err = decode("file://server/share/resources", Posix).unwrap_err();
        assert!(err.contains("remote host \"server\""), "{err}");
        assert!(decode("file:////server/share/resources", Posix).is_err());
        for style in [Posix, Windows] {
            assert!(decode("http://example.com/resources", style).is_err());
            assert!(decode("resources", style).is_err());
            assert!(decode("file:///tmp/%FF%FE", style).is_err());
            assert!(decode("file://bad%20host/x", style).is_err());
        }
        assert!(decode("C:/fmu", Posix).is_err());
        assert!(decode(r"fmu\resources", Windows).is_err());
        assert!(decode("file:relative/dir", Windows).is_err());
        assert!(decode("file:relative/dir", Posix).is_err());
    }
}
