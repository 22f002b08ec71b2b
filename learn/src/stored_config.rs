//! Training configs as they are stored (a run's row, the CLI's `config.json`, a trainer
//! state): the current [`TrainConfig`]'s fields with a `version` beside them, and the
//! migrations that bring every older version to the current struct, in one place.
//!
//! A stored config means what it meant when it was written, even after a default changes:
//! a field that did not exist yet reads as the behaviour from before it, not as today's
//! default. A config from a user (no `version`) is parsed straight into the current struct,
//! and every field it leaves out takes the current default.
//!
//! | version | what changed |
//! | --- | --- |
//! | 1 (no `version` key) | the first stored form |
//! | 2 | `action_frame` (before: the world frame) and `mctd3.mirror_probability` (before: no reflection) |
//! | 3 | `perception` (before: the exact state, `ground-truth`) and `vision` (unused before) |

use serde::{Deserialize, Deserializer, Serialize, Serializer};
use serde_json::{Map, Value};

use crate::config::{ConfigError, TrainConfig};

/// The version [`TrainConfig::to_stored`] writes.
pub const CONFIG_VERSION: u32 = 3;

/// The key that holds the version, beside the config's own fields.
pub const VERSION_KEY: &str = "version";

/// One migration: turns a config object of version `n` into one of version `n + 1`.
type Migration = fn(&mut Map<String, Value>);

/// `MIGRATIONS[i]` takes version `i + 1` to `i + 2`.
const MIGRATIONS: [Migration; (CONFIG_VERSION - 1) as usize] = [v1_to_v2, v2_to_v3];

/// Version 1 knew neither the action frame nor MCTD3's reflection: it trained in the world
/// frame and reflected nothing.
fn v1_to_v2(config: &mut Map<String, Value>) {
    config.entry("action_frame").or_insert_with(|| Value::from("world"));
    let mctd3 = config.entry("mctd3").or_insert_with(|| Value::Object(Map::new()));
    if let Value::Object(mctd3) = mctd3 {
        mctd3.entry("mirror_probability").or_insert_with(|| Value::from(0.0));
    }
}

/// Version 2 had no perception setting: its agents read the exact state.
fn v2_to_v3(config: &mut Map<String, Value>) {
    config.entry("perception").or_insert_with(|| Value::from("ground-truth"));
}

/// Brings a stored config object of any version to the current one, in place, and removes
/// its `version` key: what is left deserialises as a [`TrainConfig`]. A missing `version`
/// is version 1; a version newer than [`CONFIG_VERSION`] (written by a newer build) or not a
/// positive integer is an error naming the `version` field.
pub fn migrate(value: &mut Value) -> Result<(), ConfigError> {
    let Value::Object(config) = value else {
        return Err(ConfigError::new("", "a stored training config must be a JSON object"));
    };
    let version = match config.remove(VERSION_KEY) {
        None => 1,
        Some(v) => {
            v.as_u64().filter(|v| (1..=u64::from(CONFIG_VERSION)).contains(v)).ok_or_else(|| {
                ConfigError::new(
                    VERSION_KEY,
                    format!("must be an integer from 1 to {CONFIG_VERSION}, got {v}"),
                )
            })? as usize
        }
    };
    for migration in &MIGRATIONS[version - 1..] {
        migration(config);
    }
    Ok(())
}

impl TrainConfig {
    /// The config as stored: its fields and `"version": CONFIG_VERSION`.
    pub fn to_stored(&self) -> Value {
        // Through text, not `to_value`: that widens each f32 to f64 and stores 0.2 as
        // 0.20000000298023224; the text holds the shortest digits that read back the same f32.
        let text = serde_json::to_string(self).expect("a TrainConfig serialises to JSON");
        let mut value: Value = serde_json::from_str(&text).expect("serde_json reads its own JSON");
        if let Value::Object(config) = &mut value {
            config.insert(VERSION_KEY.into(), Value::from(CONFIG_VERSION));
        }
        value
    }

    /// Reads a stored config of any version (see [`migrate`]).
    pub fn from_stored(mut value: Value) -> Result<Self, ConfigError> {
        migrate(&mut value)?;
        serde_json::from_value(value).map_err(|e| ConfigError::new("", e.to_string()))
    }
}

/// `#[serde(with = "crate::stored_config")]` for a [`TrainConfig`] field that is stored.
pub fn serialize<S: Serializer>(config: &TrainConfig, s: S) -> Result<S::Ok, S::Error> {
    config.to_stored().serialize(s)
}

/// See [`serialize`].
pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<TrainConfig, D::Error> {
    TrainConfig::from_stored(Value::deserialize(d)?).map_err(serde::de::Error::custom)
}

#[cfg(test)]
mod tests {
    use serde_json::json;

    use super::*;
    use crate::config::ActionFrame;

    #[test]
    fn stored_numbers_have_the_f32_digits_and_read_back_the_same() {
        let cfg = TrainConfig { sim: Some(crate::Scenario::B.sim_config()), ..Default::default() };
        let stored = cfg.to_stored();
        // 0.2 m/s (scenario B's slowest speed) and friends, not 0.20000000298023224
        let text = stored.to_string();
        assert!(!text.contains("0000000"), "{text}");
        assert_eq!(TrainConfig::from_stored(stored).unwrap(), cfg);
    }

    #[test]
    fn the_current_version_round_trips() {
        let mut cfg = TrainConfig::default();
        cfg.mctd3.mirror_probability = 0.25;
        let stored = cfg.to_stored();
        assert_eq!(stored[VERSION_KEY], json!(CONFIG_VERSION));
        assert_eq!(TrainConfig::from_stored(stored).unwrap(), cfg);
    }

    #[test]
    fn version_1_means_what_it_meant_when_it_was_written() {
        // No version, no action frame, an mctd3 object without the reflection.
        let v1 = json!({"algo": "mctd3", "mctd3": {"bv_copies": 3}});
        let cfg = TrainConfig::from_stored(v1).unwrap();
        assert_eq!(cfg.action_frame, ActionFrame::World);
        assert_eq!((cfg.mctd3.mirror_probability, cfg.mctd3.bv_copies), (0.0, 3));
        // ...also without an mctd3 object at all
        assert_eq!(TrainConfig::from_stored(json!({})).unwrap().mctd3.mirror_probability, 0.0);
        // what version 1 did store is kept
        let v1 = json!({"action_frame": "platform", "mctd3": {"mirror_probability": 0.5}});
        let cfg = TrainConfig::from_stored(v1).unwrap();
        assert_eq!((cfg.action_frame, cfg.mctd3.mirror_probability), (ActionFrame::Platform, 0.5));
    }

    #[test]
    fn an_absent_field_of_the_current_version_is_the_current_default() {
        let cfg = TrainConfig::from_stored(json!({"version": CONFIG_VERSION})).unwrap();
        assert_eq!(cfg, TrainConfig::default());
        // and a user's config, which has no version, is parsed with the same defaults
        let user: TrainConfig = serde_json::from_value(json!({})).unwrap();
        assert_eq!(user, TrainConfig::default());
        assert_eq!(user.action_frame, ActionFrame::Platform);
    }

    #[test]
    fn unknown_versions_are_refused_by_name() {
        for bad in [json!(0), json!(CONFIG_VERSION + 1), json!("2"), json!(1.5), json!(null)] {
            let err = TrainConfig::from_stored(json!({"version": bad})).unwrap_err();
            assert_eq!(err.field, VERSION_KEY, "{bad}");
        }
        assert!(TrainConfig::from_stored(json!([1, 2])).is_err());
        let err = TrainConfig::from_stored(json!({"version": 2, "algo": "ppo"})).unwrap_err();
        assert!(err.message.contains("ppo"), "{err}");
    }

    #[derive(Serialize, Deserialize)]
    struct Holder {
        #[serde(with = "super")]
        config: TrainConfig,
    }

    #[test]
    fn a_stored_field_carries_its_version() {
        let text = serde_json::to_string(&Holder { config: TrainConfig::default() }).unwrap();
        assert!(text.contains(&format!("\"version\":{CONFIG_VERSION}")), "{text}");
        let back: Holder = serde_json::from_str(&text).unwrap();
        assert_eq!(back.config, TrainConfig::default());
        let old: Holder = serde_json::from_str(r#"{"config": {"seed": 7}}"#).unwrap();
        assert_eq!((old.config.seed, old.config.action_frame), (7, ActionFrame::World));
    }
}
