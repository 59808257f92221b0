//! Characters that must not hide in stored text.
//!
//! A name, a patient ID or a note is shown to other people: characters that are invisible, that
//! reorder the text around them (bidi controls) or that break lines where none is seen can make
//! one entry read as another. The class here is the Unicode general categories Cc (controls), Cf
//! (format), Zl and Zp (line and paragraph separators) plus the default-ignorable code points
//! (Unicode 15.1, `DerivedCoreProperties.txt`), written out as ranges so no table crate is needed.

/// Code points of Cf, Zl, Zp and Default_Ignorable_Code_Point (inclusive ranges, sorted);
/// Cc is `char::is_control`.
const HIDDEN: &[(u32, u32)] = &[
    (0x00AD, 0x00AD), // soft hyphen
    (0x034F, 0x034F), // combining grapheme joiner
    (0x0600, 0x0605), // Arabic number signs
    (0x061C, 0x061C), // Arabic letter mark
    (0x06DD, 0x06DD),
    (0x070F, 0x070F),
    (0x0890, 0x0891),
    (0x08E2, 0x08E2),
    (0x115F, 0x1160), // Hangul fillers
    (0x17B4, 0x17B5),
    (0x180B, 0x180F), // Mongolian variation selectors and vowel separator
    (0x200B, 0x200F), // zero-width space/joiners, LRM, RLM
    (0x2028, 0x202E), // line/paragraph separators, bidi embeddings and overrides
    (0x2060, 0x206F), // word joiner, invisible operators, bidi isolates
    (0x3164, 0x3164), // Hangul filler
    (0xFE00, 0xFE0F), // variation selectors
    (0xFEFF, 0xFEFF), // zero-width no-break space (BOM)
    (0xFFA0, 0xFFA0), // halfwidth Hangul filler
    (0xFFF0, 0xFFFB), // unassigned specials and interlinear annotation
    (0x110BD, 0x110BD),
    (0x110CD, 0x110CD),
    (0x13430, 0x1343F), // Egyptian hieroglyph format controls
    (0x1BCA0, 0x1BCA3), // shorthand format controls
    (0x1D173, 0x1D17A), // musical symbol format controls
    (0xE0000, 0xE0FFF), // tags and variation selectors supplement
];

/// True for a control, format, separator or default-ignorable character.
pub fn is_hidden(c: char) -> bool {
    if c.is_control() {
        return true;
    }
    let cp = u32::from(c);
    HIDDEN
        .binary_search_by(|&(lo, hi)| {
            if hi < cp {
                core::cmp::Ordering::Less
            } else if lo > cp {
                core::cmp::Ordering::Greater
            } else {
                core::cmp::Ordering::Equal
            }
        })
        .is_ok()
}

/// The first hidden character of `s`, if any.
pub fn first_hidden(s: &str) -> Option<char> {
    s.chars().find(|&c| is_hidden(c))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_are_sorted_and_disjoint() {
        for w in HIDDEN.windows(2) {
            assert!(w[0].0 <= w[0].1 && w[0].1 < w[1].0, "{w:x?}");
        }
    }

    #[test]
    fn finds_the_hidden_classes() {
        for c in [
            '\0',
            '\n',
            '\u{7f}',
            '\u{85}',
            '\u{AD}',
            '\u{34F}',
            '\u{200B}',
            '\u{200D}',
            '\u{2028}',
            '\u{2029}',
            '\u{202E}',
            '\u{2066}',
            '\u{FEFF}',
            '\u{FFF9}',
            '\u{E0041}',
            '\u{E01EF}',
        ] {
            assert!(is_hidden(c), "U+{:04X}", u32::from(c));
        }
        for c in [
            'a', 'é', 'İ', 'ß', '中', ' ', '-', '\u{2027}', '\u{202F}', '\u{FFFC}',
        ] {
            assert!(!is_hidden(c), "U+{:04X}", u32::from(c));
        }
        assert_eq!(first_hidden("demo\u{202E}nimda"), Some('\u{202E}'));
        assert_eq!(first_hidden("Ana Costa"), None);
    }
}
