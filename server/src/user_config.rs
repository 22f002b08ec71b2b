//! A training config as a user writes it (the CLI's `--config` file, the API's
//! `POST /api/runs` body): JSON parsed into the current [`TrainConfig`], every field it
//! leaves out taking the current default, with two conveniences:
//! - a partial `sim` object changes only the fields it names of the scenario's simulator
//!   (`{"scenario": "b", "sim": {"reward": {"landed_gain": 4}}}` is scenario B with one
//!   reward change; serde alone would fill the rest from `SimConfig::default()`, a straight
//!   line at 0.2 m/s, and quietly drop scenario B's trajectory);
//! - a config that carries a `version` (a stored one: an earlier run's `config.json` or
//!   API row) is read as stored, through `landing_learn::stored_config::migrate`.

use landing_learn::{stored_config, ConfigError, Scenario, TrainConfig};
use serde_json::{Map, Value};

/// Parses a user's config. The simulator a partial `sim` is laid over is `scenario`'s
/// when given (the CLI's `--scenario`), else the config's own scenario, else the default.
/// The error names the field by its dotted path inside the config (`td3.batch_size`);
/// the config is not validated here ([`TrainConfig::validate`]).
pub fn parse(value: Value, scenario: Option<Scenario>) -> Result<TrainConfig, ConfigError> {
    let mut value = match value {
        Value::Null => Value::Object(Map::new()),
        v => v,
    };
    if value.get(stored_config::VERSION_KEY).is_some() {
        stored_config::migrate(&mut value)?;
    }
    lay_sim_over_scenario(&mut value, scenario)?;
    serde_path_to_error::deserialize(value).map_err(|e| {
        let path = e.path().to_string();
        let message = crate::serde_message::for_people(&e.into_inner().to_string());
        ConfigError::new(if path == "." { String::new() } else { path }, message)
    })
}

/// Replaces a `sim` object in `value` by the scenario's simulator config with the object
/// laid over it ([`merge`]). A `sim` that is not an object is left for deserialisation to
/// accept (`null`: the scenario's simulator) or reject.
fn lay_sim_over_scenario(value: &mut Value, scenario: Option<Scenario>) -> Result<(), ConfigError> {
    let Some(config) = value.as_object_mut() else { return Ok(()) };
    let Some(overrides) = config.remove("sim") else { return Ok(()) };
    if !overrides.is_object() {
        config.insert("sim".into(), overrides);
        return Ok(());
    }
    let scenario = match (scenario, config.get("scenario")) {
        (Some(s), _) => s,
        (None, Some(v)) => serde_json::from_value(v.clone())
            .map_err(|e| ConfigError::new("scenario", e.to_string()))?,
        (None, None) => Scenario::default(),
    };
    let mut sim = serde_json::to_value(scenario.sim_config()).expect("a SimConfig serialises");
    merge(&mut sim, overrides);
    config.insert("sim".into(), sim);
    Ok(())
}

/// `overrides` laid over `base`: objects merge key by key, unless both carry a different
/// `kind` tag (another trajectory kind replaces the scenario's whole); other values replace.
fn merge(base: &mut Value, overrides: Value) {
    match (base, overrides) {
        (Value::Object(b), Value::Object(o))
            if o.get("kind").is_none_or(|k| b.get("kind") == Some(k)) =>
        {
            for (k, v) in o {
                match b.get_mut(&k) {
                    Some(slot) => merge(slot, v),
                    None => {
                        b.insert(k, v);
                    }
                }
            }
        }
        (slot, v) => *slot = v,
    }
}

#[cfg(test)]
mod tests {
    use landing_learn::config::TRAINING_LANDED_GAIN;
    use landing_learn::ActionFrame;
    use landing_sim::trajectory::TrajectorySpec;
    use landing_sim::SimConfig;
    use serde_json::json;

    use super::*;

    fn parse_ok(v: Value, scenario: Option<Scenario>) -> TrainConfig {
        parse(v, scenario).unwrap()
    }

    #[test]
    fn a_partial_sim_object_changes_only_what_it_names_on_the_scenario() {
        let cfg = parse_ok(json!({"sim": {"reward": {"landed_gain": 3.0}}}), None);
        let mut want = Scenario::B.sim_config();
        want.reward.landed_gain = 3.0;
        assert_eq!(cfg.sim_config(), want);
        assert_eq!(Scenario::B.sim_config().reward.landed_gain, TRAINING_LANDED_GAIN);
        // the scenario named in the config, or the one given on top of it
        let cfg = parse_ok(json!({"scenario": "a", "sim": {"time_limit_s": 5.0}}), None);
        assert_eq!(cfg.sim_config(), SimConfig { time_limit_s: 5.0, ..Scenario::A.sim_config() });
        let cfg =
            parse_ok(json!({"scenario": "b", "sim": {"time_limit_s": 5.0}}), Some(Scenario::A));
        assert_eq!(cfg.sim_config(), SimConfig { time_limit_s: 5.0, ..Scenario::A.sim_config() });
        // inside the trajectory: one field of scenario B's, or another kind altogether
        let cfg = parse_ok(json!({"sim": {"trajectory": {"speed_max_mps": 1.1}}}), None);
        let TrajectorySpec::ScenarioB(b) = cfg.sim_config().trajectory else {
            panic!("not scenario B")
        };
        let TrajectorySpec::ScenarioB(b0) = SimConfig::scenario_b().trajectory else {
            unreachable!()
        };
        assert_eq!(
            (b.speed_max_mps, b.speed_min_mps, b.redraw_period_s),
            (1.1, b0.speed_min_mps, b0.redraw_period_s)
        );
        let straight = json!({"sim": {"trajectory": {"kind": "straight", "speed_mps": 0.7}}});
        let cfg = parse_ok(straight, None);
        assert_eq!(cfg.sim_config().trajectory, TrajectorySpec::Straight { speed_mps: 0.7 });
        // no sim object: the scenario's config, untouched
        assert_eq!(parse_ok(json!({"sim": null}), None).sim, None);
        assert_eq!(parse(json!({"scenario": "c", "sim": {}}), None).unwrap_err().field, "scenario");
    }

    #[test]
    fn a_recorded_path_replaces_the_scenario_trajectory_and_bad_samples_are_named() {
        let samples = json!([
            {"t_s": 0.0, "x_m": 10.0, "y_m": 5.0, "yaw_rad": 1.0},
            {"t_s": 1.0, "x_m": 10.3, "y_m": 5.4, "yaw_rad": 1.0}
        ]);
        let cfg = parse_ok(
            json!({"sim": {"trajectory": {"kind": "recorded", "samples": samples}}}),
            None,
        );
        let TrajectorySpec::Recorded(p) = cfg.sim_config().trajectory else {
            panic!("not recorded: {:?}", cfg.sim_config().trajectory)
        };
        assert_eq!((p.samples.len(), p.samples[1].x_m), (2, 10.3));
        let bad = json!([
            {"t_s": 0.0, "x_m": 0.0, "y_m": 0.0, "yaw_rad": 0.0},
            {"t_s": 30.0, "x_m": 1.0, "y_m": 0.0, "yaw_rad": 0.0}
        ]);
        let cfg =
            parse_ok(json!({"sim": {"trajectory": {"kind": "recorded", "samples": bad}}}), None);
        let err = cfg.validate().unwrap_err();
        assert_eq!(err.field, "sim.trajectory.samples[1].t_s", "{err}");
    }

    #[test]
    fn absent_fields_take_the_current_defaults_and_a_stored_config_reads_as_stored() {
        assert_eq!(parse_ok(json!({}), None), TrainConfig::default());
        assert_eq!(parse_ok(Value::Null, None), TrainConfig::default());
        // A version-1 config (an old run's config.json, which has "version" only from 2 on,
        // cannot be told from a user's; one with `"version": 1` can).
        let old = parse_ok(json!({"version": 1, "seed": 3}), None);
        assert_eq!((old.seed, old.action_frame), (3, ActionFrame::World));
        assert_eq!(old.mctd3.mirror_probability, 0.0);
        let stored = TrainConfig { seed: 9, ..TrainConfig::default() }.with_resolved_sim();
        assert_eq!(parse_ok(stored.to_stored(), None), stored);
    }

    #[test]
    fn errors_name_the_field_by_its_path() {
        let err = parse(json!({"td3": {"batch_size": -5}}), None).unwrap_err();
        assert_eq!(err.field, "td3.batch_size");
        assert_eq!(parse(json!({"td3": {"nope": 1}}), None).unwrap_err().field, "td3.nope");
        assert_eq!(parse(json!({"version": 99}), None).unwrap_err().field, "version");
        assert!(parse(json!([1]), None).is_err());
    }
}
