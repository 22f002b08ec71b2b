//! Schemas of the OpenAPI document that derives cannot state: the user config's top
//! level (with `version` and `null`), the action log's 3-number steps, the state hash's
//! pattern, one server-sent event. Each matches what the handlers accept, and the tests
//! below hold them to the types they describe.

use landing_learn::{stored_config, ActionFrame, Algo, ObservationMode, Scenario};
use landing_sim::perception::PerceptionMode;
use utoipa::openapi::schema::{
    AdditionalProperties, ArrayBuilder, ObjectBuilder, Schema, SchemaType, Type,
};
use utoipa::openapi::RefOr;
use utoipa::PartialSchema;

/// The sections of a config left to the server's validation (their fields and ranges are
/// `GET /api/sim/default-config`'s and the defaults'; an unknown field is a 422 naming it).
const SECTIONS: [(&str, &str); 5] = [
    ("sim", "Simulator config; the fields it names are laid over the scenario's"),
    ("td3", "TD3 hyperparameters (Table II)"),
    ("mctd3", "MCTD3's buffer and discriminator settings"),
    ("acoach", "ACOACH's expert and advice settings"),
    ("validation", "Model selection during training"),
];

/// Most episodes a run may train (`TrainConfig::validate`).
pub const MAX_EPISODES: u64 = 1_000_000;

fn integer(min: u64, max: u64) -> ObjectBuilder {
    ObjectBuilder::new().schema_type(Type::Integer).minimum(Some(min)).maximum(Some(max))
}

/// An optional seed (u64): 0 to 2^64 - 1, or null. Not the derive's `format: int64`, which
/// tells clients 2^63 - 1 is the largest, while the server takes every u64.
pub fn optional_seed() -> Schema {
    integer(0, u64::MAX)
        .schema_type(SchemaType::from_iter([Type::Integer, Type::Null]))
        .description(Some("A seed, 0 to 18446744073709551615 (default 0)"))
        .into()
}

/// `CreateRun.config`: an object (or `null`, the defaults) of the current
/// `TrainConfig`'s fields, any left out taking their defaults; one with `version` is a
/// stored config, read through its migration.
pub fn user_config() -> Schema {
    let mut o = ObjectBuilder::new()
        .schema_type(SchemaType::from_iter([Type::Object, Type::Null]))
        .description(Some(
            "landing-learn's TrainConfig; every field is optional and takes its default. \
             A config with `version` is one the server stored (a run's `config`).",
        ))
        .additional_properties(Some(AdditionalProperties::<Schema>::FreeForm(false)))
        .property(
            stored_config::VERSION_KEY,
            integer(1, stored_config::CONFIG_VERSION.into())
                .description(Some("Version of a stored config (absent: the current fields)")),
        )
        .property("algo", Algo::schema())
        .property("scenario", Scenario::schema())
        .property("episodes", integer(1, MAX_EPISODES))
        .property("seed", integer(0, u64::MAX))
        .property("observation", ObservationMode::schema())
        .property("action_frame", ActionFrame::schema())
        .property(
            "perception",
            ObjectBuilder::new()
                .schema_type(Type::String)
                .enum_values(Some(PerceptionMode::ALL.map(PerceptionMode::as_str)))
                .description(Some(
                    "Where the agent's state comes from: the simulator's truth or the Landing Vision System",
                )),
        )
        .property("vision", landing_vision::VisionConfig::schema());
    for (name, what) in SECTIONS {
        let section = ObjectBuilder::new()
            .schema_type(if name == "sim" {
                SchemaType::from_iter([Type::Object, Type::Null])
            } else {
                SchemaType::new(Type::Object)
            })
            .description(Some(what));
        o = o.property(name, section);
    }
    Schema::Object(o.build())
}

/// Most steps in an action log (a 30 s episode at 20 Hz is 600).
pub const MAX_ACTIONS: usize = 20_000;

/// An action log: 1 to [`MAX_ACTIONS`] steps of (vx, vy, vz) in m/s, finite f32.
pub fn action_log() -> Schema {
    let component = ObjectBuilder::new()
        .schema_type(Type::Number)
        .format(Some(utoipa::openapi::SchemaFormat::KnownFormat(
            utoipa::openapi::KnownFormat::Float,
        )))
        .minimum(Some(-f32::MAX as f64))
        .maximum(Some(f32::MAX as f64));
    let step = ArrayBuilder::new().items(component).min_items(Some(3)).max_items(Some(3));
    Schema::Array(
        ArrayBuilder::new()
            .items(step)
            .min_items(Some(1))
            .max_items(Some(MAX_ACTIONS))
            .description(Some("(vx, vy, vz) per control step in m/s"))
            .build(),
    )
}

/// Evaluation speeds: 1 to 20 constant UGV speeds within [0, 5] m/s.
pub fn test_speeds() -> Schema {
    let speed = ObjectBuilder::new()
        .schema_type(Type::Number)
        .format(Some(utoipa::openapi::SchemaFormat::KnownFormat(
            utoipa::openapi::KnownFormat::Float,
        )))
        .minimum(Some(0.0))
        .maximum(Some(5.0));
    Schema::Array(
        ArrayBuilder::new()
            .schema_type(SchemaType::from_iter([Type::Array, Type::Null]))
            .items(speed)
            .min_items(Some(1))
            .max_items(Some(20))
            .build(),
    )
}

/// The simulator's state hash as text (`landing_sim::StateHash`): 16 lowercase hex digits.
pub fn state_hash() -> Schema {
    Schema::Object(
        ObjectBuilder::new()
            .schema_type(Type::String)
            .pattern(Some("^[0-9a-f]{16}$"))
            .description(Some("The 64-bit state hash after the last step, 16 lowercase hex digits"))
            .build(),
    )
}

/// Most tags on a run, and characters in a tag and in a run's name.
pub const MAX_TAGS: usize = 20;
pub const MAX_TAG_LEN: usize = 64;
pub const MAX_NAME_LEN: usize = 200;
/// Most characters in a run's notes, and in the runs list's search text.
pub const MAX_NOTES_LEN: usize = 10_000;
pub const MAX_SEARCH_LEN: usize = 200;

/// A run's tags: up to [`MAX_TAGS`], each 1 to [`MAX_TAG_LEN`] characters with no control
/// character (Unicode's Cc: U+0000-001F, U+007F-009F).
pub fn tags() -> Schema {
    Schema::Array(tags_array().build())
}

fn tags_array() -> ArrayBuilder {
    let tag = ObjectBuilder::new()
        .schema_type(Type::String)
        .min_length(Some(1))
        .max_length(Some(MAX_TAG_LEN))
        .pattern(Some("^[^\\u0000-\\u001f\\u007f-\\u009f]+$"));
    ArrayBuilder::new().items(tag).max_items(Some(MAX_TAGS))
}

/// An edit's tags: as [`tags`], or `null` (unchanged).
pub fn nullable_tags() -> Schema {
    Schema::Array(
        tags_array().schema_type(SchemaType::from_iter([Type::Array, Type::Null])).build(),
    )
}

/// The live stream's item, for `body = inline(RunEvent)`.
pub struct RunEvent;

impl PartialSchema for RunEvent {
    fn schema() -> RefOr<Schema> {
        run_event()
    }
}

impl utoipa::ToSchema for RunEvent {}

/// One event of a run's live stream, as the stream parser sees it.
pub fn run_event() -> RefOr<Schema> {
    let names = ["snapshot", "episode", "checkpoint", "best_policy", "status"];
    ObjectBuilder::new()
        .schema_type(Type::Object)
        .required("event")
        .required("data")
        .property("event", ObjectBuilder::new().schema_type(Type::String).enum_values(Some(names)))
        .property(
            "data",
            ObjectBuilder::new()
                .schema_type(Type::String)
                .content_media_type("application/json")
                .description(Some("`snapshot`: the run's row; the others: the event as JSON")),
        )
        .into()
}

#[cfg(test)]
mod tests {
    use landing_learn::TrainConfig;

    use super::*;

    fn properties(schema: &Schema) -> Vec<String> {
        let Schema::Object(o) = schema else { panic!("not an object schema") };
        o.properties.keys().cloned().collect()
    }

    #[test]
    fn the_config_schema_names_every_field_of_the_config_and_only_those() {
        let stored = TrainConfig::default().to_stored();
        let mut fields: Vec<String> = stored.as_object().unwrap().keys().cloned().collect();
        fields.sort();
        let mut named = properties(&user_config());
        named.sort();
        assert_eq!(named, fields);
        for (section, _) in SECTIONS {
            assert!(fields.iter().any(|f| f == section), "{section}");
        }
    }

    #[test]
    fn the_documented_bounds_are_the_validated_ones() {
        let at = |episodes: usize| TrainConfig { episodes, ..Default::default() }.validate();
        assert!(at(1).is_ok() && at(MAX_EPISODES as usize).is_ok());
        assert!(at(0).is_err() && at(MAX_EPISODES as usize + 1).is_err());
    }
}
