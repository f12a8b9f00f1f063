//! Who is who: the one rule for trainee and session ids (every way a
//! session enters — a WebSocket `hello`, an import, enrolment over REST, a
//! synthetic population — checks ids with [`check_id`]), fresh random
//! tokens, and trainee credentials.
//!
//! A credential is what an instructor hands a trainee at enrolment (a code
//! of [`CREDENTIAL_CHARS`] characters, about 50 bits) and what the trainee's
//! `hello` carries. Only its SHA-256 is stored; it is shown once.

use rand::Rng;
use sha2::{Digest, Sha256};

/// Longest id, characters.
pub const MAX_ID_CHARS: usize = 64;

/// Why an id was refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{what} must be 1–{MAX_ID_CHARS} characters of A-Za-z0-9_.- (got {shown})")]
pub struct IdError {
    /// What the id names (`trainee id`, `session id`).
    pub what: &'static str,
    /// The refused id, shortened and escaped for messages.
    pub shown: String,
}

/// Whether `s` is a valid trainee or session id: 1–64 characters of
/// `A-Za-z0-9_.-`. Safe in URLs, file names, HTML and SQL by construction.
pub fn valid_id(s: &str) -> bool {
    (1..=MAX_ID_CHARS).contains(&s.len())
        && s.bytes()
            .all(|b| b.is_ascii_alphanumeric() || b"_.-".contains(&b))
}

/// [`valid_id`] as a `Result` naming what was refused. The message shows
/// at most 40 characters of the id, escaped, so a hostile id cannot flood
/// or forge a log line.
pub fn check_id(what: &'static str, s: &str) -> Result<(), IdError> {
    if valid_id(s) {
        return Ok(());
    }
    let mut shown: String = s.chars().take(40).flat_map(char::escape_default).collect();
    if s.chars().count() > 40 {
        shown.push('…');
    }
    Err(IdError {
        what,
        shown: format!("\"{shown}\""),
    })
}

/// A fresh random identifier or token: 128 bits, hex. Not seeded: it must be
/// unpredictable (simulation RNGs are all seeded; this is not one of them).
pub fn random_id() -> String {
    let v: u128 = rand::rng().random();
    format!("{v:032x}")
}

/// Characters of a credential (without the separator).
pub const CREDENTIAL_CHARS: usize = 10;

/// Crockford's base-32 alphabet: no I, L, O, U, so a code read aloud or
/// copied by hand is not mistyped.
const ALPHABET: &[u8; 32] = b"0123456789ABCDEFGHJKMNPQRSTVWXYZ";

/// A fresh trainee credential, e.g. `7KQ2M-XH4PA` (50 random bits).
pub fn new_credential() -> String {
    let mut rng = rand::rng();
    let mut out = String::with_capacity(CREDENTIAL_CHARS + 1);
    for k in 0..CREDENTIAL_CHARS {
        if k == CREDENTIAL_CHARS / 2 {
            out.push('-');
        }
        out.push(char::from(ALPHABET[rng.random_range(0..ALPHABET.len())]));
    }
    out
}

/// The stored form of a credential: SHA-256 (hex) of its normalised text
/// (upper case, without separators or spaces), so `7kq2m xh4pa` matches.
pub fn credential_hash(credential: &str) -> String {
    let normal: String = credential
        .chars()
        .filter(|c| c.is_ascii_alphanumeric())
        .map(|c| c.to_ascii_uppercase())
        .collect();
    sha256_hex(normal.as_bytes())
}

/// SHA-256 of `bytes`, lower-case hex (64 characters): credentials' stored
/// form and the fingerprints of files (a scorer manifest, a checkpoint).
pub fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// Constant-time equality of two secrets (tokens, hashes): the time taken
/// does not depend on where they differ.
pub fn same_secret(a: &str, b: &str) -> bool {
    a.len() == b.len()
        && a.bytes()
            .zip(b.bytes())
            .fold(0u8, |acc, (x, y)| acc | (x ^ y))
            == 0
}

/// Whether `credential` is the one stored as `stored_hash`.
pub fn credential_matches(credential: &str, stored_hash: &str) -> bool {
    same_secret(&credential_hash(credential), stored_hash)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_id_rule_refuses_markup_paths_quotes_and_long_ids() {
        for good in ["trainee-1", "a", "A.b_c-9", &"x".repeat(64)] {
            assert!(check_id("trainee id", good).is_ok(), "{good}");
        }
        for bad in [
            "",
            "<img src=x onerror=alert(1)>",
            "../etc",
            "a b",
            "quote\"d",
            "é",
            &"x".repeat(65),
        ] {
            assert!(check_id("trainee id", bad).is_err(), "{bad}");
        }
        let long = check_id("session id", &"<".repeat(1_000_000)).expect_err("refused");
        assert!(long.to_string().len() < 200, "the message stays short");
        assert!(long.to_string().starts_with("session id must be"));
    }

    #[test]
    fn credentials_are_random_readable_and_match_only_themselves() {
        let a = new_credential();
        let b = new_credential();
        assert_ne!(a, b);
        assert_eq!(a.len(), CREDENTIAL_CHARS + 1);
        assert!(a.chars().all(|c| c == '-' || ALPHABET.contains(&(c as u8))));
        let stored = credential_hash(&a);
        assert!(credential_matches(&a, &stored));
        assert!(credential_matches(
            &a.to_lowercase().replace('-', " "),
            &stored
        ));
        assert!(!credential_matches(&b, &stored));
        assert!(!credential_matches("", &stored));
    }

    #[test]
    fn same_secret_compares_whole_strings() {
        assert!(same_secret("abc", "abc"));
        assert!(!same_secret("abc", "abd"));
        assert!(!same_secret("abc", "abcd"));
    }
}
