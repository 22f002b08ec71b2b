//! Recording ids: the only thing a replay link carries, so they must be unguessable.

use landing_db::RecordingId;
use rand::Rng;

/// 96 random bits from the OS-seeded ChaCha `ThreadRng`.
pub fn new_recording_id() -> RecordingId {
    let mut b = [0u8; 12];
    rand::rng().fill(&mut b);
    RecordingId::from_bits(b)
}
