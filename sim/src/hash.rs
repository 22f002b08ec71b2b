//! A running 64-bit FNV-1a hash over the bit patterns of the simulated state,
//! used to prove bit-identical trajectories (golden tests, replay verification).
//! It is an integrity check, not a cryptographic digest. [`StateHash`] is its value as it
//! travels, parsed and checked wherever it comes in as text.

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct StateHasher(u64);

impl Default for StateHasher {
    fn default() -> Self {
        Self(0xcbf2_9ce4_8422_2325)
    }
}

impl StateHasher {
    pub fn write_u32(&mut self, v: u32) {
        for b in v.to_le_bytes() {
            self.0 ^= b as u64;
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    pub fn write_f32(&mut self, v: f32) {
        self.write_u32(v.to_bits());
    }
    pub fn write_f32s(&mut self, vs: &[f32]) {
        for &v in vs {
            self.write_f32(v);
        }
    }
    pub fn value(&self) -> u64 {
        self.0
    }
    pub fn hex(&self) -> String {
        self.state_hash().to_string()
    }
    /// The hash so far as a [`StateHash`].
    pub fn state_hash(&self) -> StateHash {
        StateHash(self.0)
    }
}

/// A state hash as it travels (a step's `state_hash`, a recording's `final_state_hash`):
/// exactly [`StateHash::HEX_DIGITS`] lowercase hex digits, as [`StateHasher::hex`] writes
/// them. Parsing refuses anything else, so two hashes are equal exactly when their
/// trajectories' hashes are, and a malformed one is an error at the edge, not a mismatch.
/// In JSON it is that string.
#[derive(
    Clone, Copy, Debug, Default, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize,
)]
#[serde(try_from = "String", into = "String")]
pub struct StateHash(u64);

/// Why a string is not a [`StateHash`].
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("must be {} lowercase hex digits (0-9, a-f)", StateHash::HEX_DIGITS)]
pub struct StateHashError;

impl StateHash {
    /// The width of the text form: a `u64` in hex.
    pub const HEX_DIGITS: usize = 16;

    pub fn parse(s: &str) -> Result<Self, StateHashError> {
        let lower_hex = |b: &u8| b.is_ascii_digit() || (b'a'..=b'f').contains(b);
        if s.len() != Self::HEX_DIGITS || !s.as_bytes().iter().all(lower_hex) {
            return Err(StateHashError);
        }
        u64::from_str_radix(s, 16).map(StateHash).map_err(|_| StateHashError)
    }
}

impl std::fmt::Display for StateHash {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{:016x}", self.0)
    }
}

impl std::str::FromStr for StateHash {
    type Err = StateHashError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::parse(s)
    }
}

impl TryFrom<String> for StateHash {
    type Error = StateHashError;
    fn try_from(s: String) -> Result<Self, Self::Error> {
        Self::parse(&s)
    }
}

impl From<StateHash> for String {
    fn from(h: StateHash) -> String {
        h.to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_state_hash_is_sixteen_lowercase_hex_digits() {
        let h = StateHash::parse("0123456789abcdef").unwrap();
        assert_eq!(h.to_string(), "0123456789abcdef");
        assert_eq!(StateHash::parse("0000000000000000"), Ok(StateHash::default()));
        for bad in [
            "",
            "0123456789abcde",   // 15 digits
            "0123456789abcdef0", // 17
            "0123456789ABCDEF",  // upper case
            "0123456789abcdeg",  // not hex
            "+123456789abcdef",  // a sign from_str_radix would take
            " 123456789abcdef",
            "0123456789abcdé", // 16 bytes, not 16 digits
        ] {
            assert_eq!(StateHash::parse(bad), Err(StateHashError), "{bad:?}");
        }
    }

    #[test]
    fn a_state_hash_round_trips_as_the_hashers_hex_string() {
        let mut hasher = StateHasher::default();
        hasher.write_f32s(&[1.0, -2.5]);
        let h = hasher.state_hash();
        assert_eq!(h.to_string(), hasher.hex());
        assert_eq!(StateHash::parse(&hasher.hex()), Ok(h));
        let json = serde_json::to_string(&h).unwrap();
        assert_eq!(json, format!("\"{}\"", hasher.hex()));
        assert_eq!(serde_json::from_str::<StateHash>(&json).unwrap(), h);
        let e = serde_json::from_str::<StateHash>("\"0123456789ABCDEF\"").unwrap_err();
        assert!(e.to_string().contains("lowercase hex"), "{e}");
        assert!(serde_json::from_str::<StateHash>("12").is_err(), "a number is not a hash");
    }
}
