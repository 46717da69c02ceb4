//! The console's session token: whoever holds it may draw (console::session).

/// The environment variable through which the supervisor hands the console its token (not the
/// command line, which every user of the machine can read in `ps`).
pub const TOKEN_ENV: &str = "AVATAR_CONSOLE_TOKEN";

/// `N` bytes from the kernel's random source.
pub fn random_bytes<const N: usize>() -> Result<[u8; N], String> {
    let mut b = [0u8; N];
    let mut f = std::fs::File::open("/dev/urandom").map_err(|e| format!("/dev/urandom: {e}"))?;
    std::io::Read::read_exact(&mut f, &mut b).map_err(|e| format!("/dev/urandom: {e}"))?;
    Ok(b)
}

/// A new token: 128 bits from the kernel's random source, as 32 hex digits.
pub fn new() -> Result<String, String> {
    Ok(random_bytes::<16>()?.iter().map(|x| format!("{x:02x}")).collect())
}

#[cfg(test)]
mod tests {
    #[test]
    fn tokens_are_32_hex_digits_and_differ() {
        let (a, b) = (super::new().unwrap(), super::new().unwrap());
        assert_eq!(a.len(), 32);
        assert!(a.chars().all(|c| c.is_ascii_hexdigit()));
        assert_ne!(a, b);
    }
}
