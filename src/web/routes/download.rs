//! File downloads: the `Content-Disposition` header and its file name.

/// A file name safe in a `Content-Disposition` header, ending in `.{ext}`; `fallback` (without
/// the extension) when nothing of `name` is left.
fn safe_file_name(name: &str, ext: &str, fallback: &str) -> String {
    let s: String = name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || matches!(c, ' ' | '-' | '_' | '.') {
                c
            } else {
                '_'
            }
        })
        .take(120)
        .collect();
    with_extension(if s.trim().is_empty() { fallback } else { &s }, ext)
}

fn with_extension(name: &str, ext: &str) -> String {
    if name
        .strip_suffix(ext)
        .is_some_and(|stem| stem.ends_with('.'))
    {
        name.to_owned()
    } else {
        format!("{name}.{ext}")
    }
}

/// The `Content-Disposition` of a download named `name` with extension `ext` (added when
/// missing): an ASCII `filename` every client understands, plus the real name (accents and all)
/// as RFC 6266 `filename*` when it differs; `fallback` names a download whose name is empty.
pub fn content_disposition(name: &str, ext: &str, fallback: &str) -> String {
    let ascii = safe_file_name(name, ext, fallback);
    let real: String = name
        .chars()
        // Controls, bidi overrides and invisible characters would make the saved name read as
        // another one (`bioglove_wire::text::is_hidden`).
        .filter(|c| !bioglove_wire::text::is_hidden(*c) && !matches!(c, '/' | '\\'))
        .take(120)
        .collect();
    let real = real.trim();
    let real = if real.is_empty() {
        String::new()
    } else {
        with_extension(real, ext)
    };
    if real.is_empty() || real == ascii {
        return format!("attachment; filename=\"{ascii}\"");
    }
    let mut encoded = String::new();
    for b in real.bytes() {
        // RFC 5987 attr-char: sent as is; everything else percent-encoded.
        if b.is_ascii_alphanumeric() || b"!#$&+-.^_`|~".contains(&b) {
            encoded.push(b as char);
        } else {
            encoded.push_str(&format!("%{b:02X}"));
        }
    }
    format!("attachment; filename=\"{ascii}\"; filename*=UTF-8''{encoded}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn file_names_are_sanitised() {
        let safe = |n| safe_file_name(n, "txt", "raw-log");
        let disposition = |n| content_disposition(n, "txt", "raw-log");
        assert_eq!(safe("P-001 14122026 101500"), "P-001 14122026 101500.txt");
        assert_eq!(safe("a\"b\r\nc"), "a_b__c.txt");
        assert_eq!(safe(""), "raw-log.txt");
        assert_eq!(
            disposition("P-001 14122026 101500"),
            "attachment; filename=\"P-001 14122026 101500.txt\""
        );
        assert_eq!(
            disposition("José\"; x=\r\n/..\\a"),
            "attachment; filename=\"Jos___ x____.._a.txt\"; filename*=UTF-8''Jos%C3%A9%22%3B%20x%3D..a.txt"
        );
        assert!(disposition("").ends_with("filename=\"raw-log.txt\""));
        // A bidi override (it would show "P-001txt.exe" as "P-001exe.txt") or an invisible
        // character never reaches `filename*`.
        let d = disposition("Paciente\u{202E}exe.\u{200B}ção");
        assert!(!d.contains("%E2%80%AE") && !d.contains("%E2%80%8B"), "{d}");
        assert!(
            d.ends_with("filename*=UTF-8''Pacienteexe.%C3%A7%C3%A3o.txt"),
            "{d}"
        );
    }

    #[test]
    fn the_extension_is_added_once() {
        assert_eq!(
            content_disposition("log.txt", "txt", "raw-log"),
            "attachment; filename=\"log.txt\""
        );
        assert_eq!(
            content_disposition("export", "csv", "evaluations"),
            "attachment; filename=\"export.csv\""
        );
        assert_eq!(with_extension("notxt", "txt"), "notxt.txt");
    }
}
