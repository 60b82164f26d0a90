//! Text from inputs (titles, muscle names, file contents quoted in errors) made safe to
//! show: on a terminal, where an ESC starts a control sequence and a bidirectional
//! override (U+202E) reverses what follows, and in SVG, where most C0 control characters
//! (NUL, ESC, …) are not allowed in XML at all.

use std::borrow::Cow;
use std::fmt::Write;

/// Whether `c` must not reach a terminal or an SVG file as it is: a control character
/// (C0 but tab and newline, DEL, C1), a bidirectional formatting character (U+061C,
/// U+200E, U+200F, U+202A–U+202E, U+2066–U+2069), a line or paragraph separator
/// (U+2028, U+2029) or the byte-order mark U+FEFF.
pub fn is_unsafe(c: char) -> bool {
    (c.is_control() && c != '\n' && c != '\t')
        || matches!(
            c,
            '\u{061c}'
                | '\u{200e}'
                | '\u{200f}'
                | '\u{202a}'..='\u{202e}'
                | '\u{2066}'..='\u{2069}'
                | '\u{2028}'
                | '\u{2029}'
                | '\u{feff}'
        )
}

/// `s` with every character of [`is_unsafe`] written as a Rust escape (`\u{1b}`, `\u{202e}`),
/// visible and inert; borrowed when there is none. Newlines and tabs are kept (messages
/// of several lines).
pub fn printable(s: &str) -> Cow<'_, str> {
    if !s.chars().any(is_unsafe) {
        return Cow::Borrowed(s);
    }
    let mut out = String::with_capacity(s.len() + 8);
    for c in s.chars() {
        if is_unsafe(c) {
            // Writing to a String cannot fail.
            let _ = write!(out, "\\u{{{:x}}}", u32::from(c));
        } else {
            out.push(c);
        }
    }
    Cow::Owned(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn control_and_bidi_characters_are_escaped_and_the_rest_kept() {
        assert!(matches!(printable("vasti µs 30°\n\tok"), Cow::Borrowed(_)));
        assert_eq!(
            printable("a\u{1b}[31mred\u{0}b\u{202e}cba\u{7f}\u{85}\r"),
            "a\\u{1b}[31mred\\u{0}b\\u{202e}cba\\u{7f}\\u{85}\\u{d}"
        );
        for c in ['\u{2066}', '\u{2069}', '\u{200f}', '\u{feff}', '\u{2028}'] {
            let s = c.to_string();
            let p = printable(&s);
            assert!(!p.contains(c) && p.starts_with("\\u{"), "{c:?}: {p}");
        }
        // Nothing unsafe is left, whatever the input.
        let all: String = (0u32..0x3000).filter_map(char::from_u32).collect();
        assert!(!printable(&all).chars().any(is_unsafe));
    }
}
