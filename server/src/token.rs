//! The access token (`--token`, `LANDING_LAB_TOKEN`, `--token-file`): a secret that is
//! checked once when read, compared in constant time, and never shown (`{:?}` prints
//! `AccessToken(redacted)`; there is no `Display`).

use std::sync::Arc;

/// A token a mutating request must carry as `Authorization: Bearer <token>`.
#[derive(Clone)]
pub struct AccessToken(Arc<str>);

/// Why a string is not an [`AccessToken`]; the message never holds the string.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum AccessTokenError {
    #[error("the token must be at least {} characters", AccessToken::MIN_CHARS)]
    TooShort,
    /// Anything else could not arrive in an `Authorization` header as sent, so no request
    /// would ever match it.
    #[error("the token must be printable ASCII without spaces (`!` to `~`)")]
    NotPrintableAscii,
}

impl AccessToken {
    pub const MIN_CHARS: usize = 8;

    pub fn parse(s: &str) -> Result<Self, AccessTokenError> {
        if !s.bytes().all(|b| b.is_ascii_graphic()) {
            return Err(AccessTokenError::NotPrintableAscii);
        }
        if s.len() < Self::MIN_CHARS {
            return Err(AccessTokenError::TooShort);
        }
        Ok(AccessToken(Arc::from(s)))
    }

    /// Whether `given` is this token, compared in constant time (its length aside).
    pub fn matches(&self, given: &str) -> bool {
        use subtle::ConstantTimeEq;
        bool::from(given.as_bytes().ct_eq(self.0.as_bytes()))
    }
}

impl std::fmt::Debug for AccessToken {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("AccessToken(redacted)")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_token_is_eight_printable_ascii_characters_or_more() {
        assert!(AccessToken::parse("s3cret-token").is_ok());
        assert!(AccessToken::parse("12345678").is_ok());
        assert_eq!(AccessToken::parse("1234567").unwrap_err(), AccessTokenError::TooShort);
        assert_eq!(AccessToken::parse("").unwrap_err(), AccessTokenError::TooShort);
        for bad in ["secret token", "secret-tökén", "secret-token\n", "\tsecret-token"] {
            assert_eq!(
                AccessToken::parse(bad).unwrap_err(),
                AccessTokenError::NotPrintableAscii,
                "{bad:?}"
            );
        }
    }

    #[test]
    fn a_token_matches_itself_only_and_never_shows() {
        let t = AccessToken::parse("s3cret-token").unwrap();
        assert!(t.matches("s3cret-token"));
        for other in ["s3cret-toke", "s3cret-token2", "S3CRET-TOKEN", ""] {
            assert!(!t.matches(other), "{other:?}");
        }
        assert_eq!(format!("{t:?}"), "AccessToken(redacted)");
        assert_eq!(format!("{:?}", Some(t.clone())), "Some(AccessToken(redacted))");
        let e = AccessToken::parse("short!").unwrap_err();
        assert!(!format!("{e} {e:?}").contains("short!"));
    }
}
