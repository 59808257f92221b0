//! Random values from the operating system: tokens, file names, one-time passwords.

/// `N` random bytes.
pub fn bytes<const N: usize>() -> [u8; N] {
    let mut b = [0u8; N];
    // The OS generator failing is not recoverable: no secure token can be made without it.
    getrandom::fill(&mut b).expect("operating system random number generator");
    b
}

/// Lower-case hex of `N` random bytes (CSRF tokens, unique names).
pub fn hex<const N: usize>() -> String {
    bytes::<N>().iter().map(|b| format!("{b:02x}")).collect()
}

/// A random one-time password: 16 characters from an alphabet without look-alikes (no 0/O, 1/l/I),
/// about 92 bits, in groups of four.
pub fn one_time_password() -> String {
    const ALPHABET: &[u8] = b"abcdefghijkmnpqrstuvwxyzABCDEFGHJKLMNPQRSTUVWXYZ23456789";
    let bytes = bytes::<32>();
    let mut out = String::with_capacity(19);
    let mut n = 0;
    for b in bytes {
        // Rejection sampling keeps the characters uniform.
        if (b as usize) < 256 - 256 % ALPHABET.len() {
            if n > 0 && n % 4 == 0 {
                out.push('-');
            }
            out.push(ALPHABET[b as usize % ALPHABET.len()] as char);
            n += 1;
            if n == 16 {
                return out;
            }
        }
    }
    // Very unlikely (more than 16 of 32 bytes rejected): draw again.
    one_time_password()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_time_passwords_are_long_varied_and_unambiguous() {
        let a = one_time_password();
        let b = one_time_password();
        assert_ne!(a, b);
        assert_eq!(a.len(), 19);
        assert!(!a.contains(['0', 'O', '1', 'l', 'I']));
    }

    #[test]
    fn hex_has_two_digits_per_byte() {
        let h = hex::<6>();
        assert_eq!(h.len(), 12);
        assert!(
            h.chars()
                .all(|c| c.is_ascii_hexdigit() && !c.is_ascii_uppercase())
        );
    }
}
