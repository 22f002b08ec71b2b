//! Recording ids: the only thing a replay link carries, so they must be unguessable.

use rand::Rng;

/// 96 random bits from the OS-seeded ChaCha `ThreadRng`, as 24 hex digits.
pub fn new_recording_id() -> String {
    let mut b = [0u8; 12];
    rand::rng().fill(&mut b);
    b.iter().map(|x| format!("{x:02x}")).collect()
}
