//! What a new password must be (OWASP ASVS 4.0 V2.1): long enough, not one of the passwords
//! that attackers try first, and not the account's own name. No composition rules: a long
//! phrase of ordinary words is a good password.

use std::collections::HashSet;
use std::sync::LazyLock;

/// Password length bounds, in characters.
pub const LENGTH: std::ops::RangeInclusive<usize> = 12..=128;

/// The most frequent passwords of public leaks (see `common-passwords.README.md`).
static COMMON: LazyLock<HashSet<&'static str>> =
    LazyLock::new(|| include_str!("common-passwords.txt").lines().collect());

/// Number of entries of the shipped list.
pub fn common_list_len() -> usize {
    COMMON.len()
}

/// The account a password is for: it must not be any of these names.
#[derive(Clone, Copy, Debug, Default)]
pub struct Owner<'a> {
    /// The username.
    pub username: &'a str,
    /// Given name.
    pub first_name: &'a str,
    /// Family name.
    pub last_name: &'a str,
}

/// Letters and digits only, lower-cased: how names and passwords are compared.
fn letters_and_digits(s: &str) -> String {
    s.chars()
        .filter(|c| c.is_alphanumeric())
        .flat_map(char::to_lowercase)
        .collect()
}

/// The password without the digits, symbols and spaces before and after it ("Password1234!"
/// is "password"), lower-cased.
fn core(s: &str) -> String {
    s.trim_matches(|c: char| !c.is_alphabetic()).to_lowercase()
}

/// True when the text is a short unit repeated ("aaaaaaaaaaaa", "abcabcabcabc").
fn is_repetition(chars: &[char]) -> bool {
    (1..=4).any(|unit| {
        chars.len() > unit && chars.iter().enumerate().all(|(i, c)| *c == chars[i % unit])
    })
}

/// True when every character follows the previous one by the same step of one, up or down
/// ("abcdefghijkl", "987654321098": digits wrap around).
fn is_sequence(chars: &[char]) -> bool {
    let step = |a: char, b: char| -> i64 {
        if a.is_ascii_digit() && b.is_ascii_digit() {
            let d = (b as i64 - a as i64).rem_euclid(10);
            if d == 9 { -1 } else { d }
        } else {
            b as i64 - a as i64
        }
    };
    let steps: Vec<i64> = chars.windows(2).map(|w| step(w[0], w[1])).collect();
    !steps.is_empty() && (steps.iter().all(|d| *d == 1) || steps.iter().all(|d| *d == -1))
}

/// Checks a new password for `owner`; the error says what to change.
pub fn check(password: &str, owner: Owner<'_>) -> Result<(), String> {
    let chars: Vec<char> = password.chars().collect();
    if !LENGTH.contains(&chars.len()) {
        return Err(format!(
            "The password must have {} to {} characters (a few ordinary words make a good one).",
            LENGTH.start(),
            LENGTH.end()
        ));
    }
    if password.trim().is_empty() || is_repetition(&chars) || is_sequence(&chars) {
        return Err(
            "The password is a repeated or consecutive run of characters: choose one that is harder to guess."
                .into(),
        );
    }
    let plain = letters_and_digits(password);
    let first = letters_and_digits(owner.first_name);
    let last = letters_and_digits(owner.last_name);
    let names = [
        letters_and_digits(owner.username),
        first.clone(),
        last.clone(),
        format!("{first}{last}"),
        format!("{last}{first}"),
    ];
    let bare = core(password);
    let bare_plain = letters_and_digits(&bare);
    if names
        .iter()
        .any(|n| !n.is_empty() && (*n == plain || *n == bare_plain))
    {
        return Err("The password must not be your username or your name.".into());
    }
    let lower = password.to_lowercase();
    if COMMON.contains(lower.as_str())
        || COMMON.contains(plain.as_str())
        || (!bare.is_empty() && COMMON.contains(bare.as_str()))
    {
        return Err(
            "This password is on the list of the most common passwords, which attackers try first: choose another."
                .into(),
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    const ANNA: Owner<'static> = Owner {
        username: "anna.silva",
        first_name: "Anna",
        last_name: "Silva",
    };

    #[test]
    fn the_list_has_tens_of_thousands_of_entries() {
        assert!(common_list_len() >= 29_000, "{}", common_list_len());
        assert!(COMMON.contains("password"));
    }

    #[test]
    fn weak_passwords_are_refused() {
        for weak in [
            "short",
            "ten chars!",
            "            ",
            "aaaaaaaaaaaa",
            "abcabcabcabc",
            "012345678901",
            "abcdefghijkl",
            "password1234",
            "PASSWORD1234",
            "Password123!",
            "qwertyuiop12",
            "1234567890123",
            "anna.silva12",
            "AnnaSilva2024",
            "silva anna!!",
            "baseball2024",
        ] {
            assert!(check(weak, ANNA).is_err(), "{weak:?} was accepted");
        }
    }

    #[test]
    fn long_uncommon_passwords_pass() {
        for good in [
            "correct horse battery staple",
            "fixture password 1",
            "glove wrist 2026 tram",
            "Anna likes long walks",
            "çaféçaféçafé au lait",
        ] {
            assert_eq!(check(good, ANNA), Ok(()), "{good:?}");
        }
        assert!(check(&"x".repeat(129), ANNA).is_err());
    }
}
