//! A study request (`POST /api/studies`, `landing-lab study`) checked and expanded into
//! its cells: one training run per algorithm x scenario x variant x seed, each with its
//! full, validated config, and the test every resulting policy gets.

use std::collections::BTreeMap;

use landing_db::NewStudyCell;
use landing_learn::{Algo, Scenario, TrainConfig};
use rand::{Rng, SeedableRng};
use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};
use utoipa::ToSchema;

use crate::api::error::{invalid, ApiResult};
use crate::api::runs::{validate_create, CreateRun};
use crate::api::schemas::MAX_NAME_LEN;
use crate::policy_test::{PerceptionName, SuiteName, TestPlan};

/// Most cells (training runs) one study may hold.
pub const MAX_CELLS: usize = 1000;
const MAX_SEEDS: u32 = 100;
const MAX_VARIANTS: usize = 100;
const MAX_SWEEP_FIELDS: usize = 8;

/// A preset matrix; the request's own fields override its values.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, Serialize, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum StudyPreset {
    /// The paper's evaluation (VI-B, VI-C): td3, td3-acoach, mctd3 (the ablation without
    /// advice) and lcs on scenarios A and B, 10 seeds, 400 episodes, every policy tested
    /// at 0, 0.2, 0.5 and 1.0 m/s with 100 trials.
    Paper,
}

/// Which of a run's policies the study tests.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize, Serialize, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum TestedPolicy {
    /// The best policy kept by validation (the latest one when validation kept none).
    #[default]
    Best,
    /// The policy at the end of training.
    Last,
}

/// The test every policy of the study gets (as `POST /api/runs/{id}/evaluations`).
#[derive(Clone, Debug, Default, Deserialize, Serialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct StudyTests {
    pub suite: Option<SuiteName>,
    /// Constant UGV speeds, 1 to 20 within [0, 5] m/s (default 0, 0.2, 0.5, 1.0).
    #[schema(schema_with = crate::api::schemas::test_speeds)]
    pub speeds_mps: Option<Vec<f32>>,
    /// Episodes per condition, 1 to 1000 (default 100).
    #[schema(minimum = 1, maximum = 1000)]
    pub trials: Option<u32>,
    /// Base seed of the test episodes (default 0).
    #[schema(schema_with = crate::api::schemas::optional_seed)]
    pub seed: Option<u64>,
    /// Default: each run's own perception.
    pub perception: Option<PerceptionName>,
    pub policy: Option<TestedPolicy>,
}

/// A range a random search draws a field's value from.
#[derive(Clone, Debug, Deserialize, Serialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct SweepRange {
    pub min: f64,
    pub max: f64,
    /// Draw uniformly in log space (both bounds > 0): for learning rates.
    #[serde(default)]
    pub log: bool,
    /// Round the drawn value to an integer: for sizes and counts.
    #[serde(default)]
    pub integer: bool,
}

/// Config variants: a grid over listed values, or random draws from ranges. Fields are
/// dotted paths into the training config (`td3.actor_lr`, `mctd3.mirror_probability`,
/// `sim.reward.landed_gain`).
#[derive(Clone, Debug, Deserialize, Serialize, ToSchema)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum Sweep {
    /// Every combination of the listed values.
    Grid(BTreeMap<String, Vec<Value>>),
    /// `samples` draws, each field from its range.
    Random { fields: BTreeMap<String, SweepRange>, samples: u32, seed: Option<u64> },
}

/// A new study.
#[derive(Clone, Debug, Default, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct CreateStudy {
    /// 1 to 200 characters (default: the preset's name, or "study").
    #[schema(min_length = 1, max_length = 200, pattern = "\\S")]
    pub name: Option<String>,
    pub preset: Option<StudyPreset>,
    /// Algorithms (default: the preset's, else lcs), each once.
    #[schema(min_items = 1, max_items = 4)]
    pub algos: Option<Vec<Algo>>,
    /// Training scenarios (default: the preset's, else b), each once.
    #[schema(min_items = 1, max_items = 2)]
    pub scenarios: Option<Vec<Scenario>>,
    /// Seeds per algorithm, scenario and variant, 1 to 100: seeds `first_seed`, +1, ...
    /// (default: the preset's, else 1).
    #[schema(minimum = 1, maximum = 100)]
    pub seeds: Option<u32>,
    /// Default 0.
    #[schema(schema_with = crate::api::schemas::optional_seed)]
    pub first_seed: Option<u64>,
    /// Training episodes of every run (default: the preset's, else the config's).
    #[schema(minimum = 1)]
    pub episodes: Option<u32>,
    /// A training config laid under every run, as `POST /api/runs`'s `config`
    /// (`{"perception": "vision"}`); the matrix sets `algo`, `scenario`, `seed` and `episodes`.
    #[serde(default)]
    #[schema(schema_with = crate::api::schemas::user_config)]
    pub config: Value,
    pub sweep: Option<Sweep>,
    pub tests: Option<StudyTests>,
    /// Tags given to every run, as `POST /api/runs`'s (checked the same way).
    #[serde(default)]
    #[schema(schema_with = crate::api::schemas::tags)]
    pub tags: Vec<String>,
}

/// One config variant: the values it sets, and its label (`''` for the base config).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Variant {
    pub label: String,
    pub values: BTreeMap<String, Value>,
}

/// A study request resolved (preset applied, defaults filled, variants drawn): what is
/// stored as the study's `spec`, and all that is needed to test its policies.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct StudySpec {
    pub name: String,
    pub preset: Option<StudyPreset>,
    pub algos: Vec<Algo>,
    pub scenarios: Vec<Scenario>,
    pub seeds: u32,
    pub first_seed: u64,
    pub episodes: Option<u32>,
    pub config: Value,
    pub sweep: Option<Sweep>,
    pub variants: Vec<Variant>,
    pub tests: StudyTests,
    pub tags: Vec<String>,
}

impl StudySpec {
    /// The test its policies get, checked.
    pub fn test_plan(&self) -> ApiResult<TestPlan> {
        let t = &self.tests;
        TestPlan::validate("tests.", t.suite, t.speeds_mps.clone(), t.trials, t.seed, t.perception)
    }

    pub fn tested_policy(&self) -> TestedPolicy {
        self.tests.policy.unwrap_or_default()
    }
}

/// A checked study: its spec and its cells, in order (variant, algorithm, scenario, seed).
pub struct StudyPlan {
    pub spec: StudySpec,
    pub cells: Vec<NewStudyCell>,
    /// `configs[i]` is the validated config of `cells[i]`'s run, as it is stored.
    pub configs: Vec<TrainConfig>,
}

/// Checks a request and expands it; every run's config is validated as `POST /api/runs`
/// would, and the error names the field (prefixed by the variant that set it).
pub fn plan(req: CreateStudy) -> ApiResult<StudyPlan> {
    let paper = req.preset == Some(StudyPreset::Paper);
    let name = req.name.unwrap_or_else(|| if paper { "paper".into() } else { "study".into() });
    if name.trim().is_empty() || name.chars().count() > MAX_NAME_LEN {
        return Err(invalid(
            "name",
            format!("must be 1 to {MAX_NAME_LEN} characters, not all blank"),
        ));
    }
    let algos = req.algos.unwrap_or_else(|| {
        if paper {
            vec![Algo::Td3, Algo::Td3Acoach, Algo::Mctd3, Algo::Lcs]
        } else {
            vec![Algo::Lcs]
        }
    });
    let scenarios = req.scenarios.unwrap_or_else(|| {
        if paper {
            vec![Scenario::A, Scenario::B]
        } else {
            vec![Scenario::B]
        }
    });
    check_distinct("algos", &algos)?;
    check_distinct("scenarios", &scenarios)?;
    let seeds = req.seeds.unwrap_or(if paper { 10 } else { 1 });
    if !(1..=MAX_SEEDS).contains(&seeds) {
        return Err(invalid("seeds", format!("must be within [1, {MAX_SEEDS}], got {seeds}")));
    }
    let first_seed = req.first_seed.unwrap_or(0);
    if first_seed.checked_add(seeds as u64).is_none() {
        return Err(invalid("first_seed", "too large for that many seeds"));
    }
    let episodes = req.episodes.or(paper.then_some(400));
    if episodes == Some(0) {
        return Err(invalid("episodes", "must be at least 1"));
    }
    match &req.config {
        Value::Null => {}
        Value::Object(config) => {
            // What the matrix sets is not taken from the base config: there it would be
            // overwritten unchecked.
            for &field in MATRIX_FIELDS.iter().filter(|&&f| f != "episodes") {
                if config.contains_key(field) {
                    return Err(invalid(
                        format!("config.{field}"),
                        "set by the study's matrix (algos, scenarios, seeds, first_seed)",
                    ));
                }
            }
            if episodes.is_some() && config.contains_key("episodes") {
                return Err(invalid(
                    "config.episodes",
                    "give the episodes once: in the config or as the study's (the paper preset sets 400)",
                ));
            }
        }
        _ => return Err(invalid("config", "must be an object")),
    }
    let variants = match &req.sweep {
        None => vec![Variant { label: String::new(), values: BTreeMap::new() }],
        Some(sweep) => variants(sweep)?,
    };
    let n_cells = variants.len() * algos.len() * scenarios.len() * seeds as usize;
    if n_cells == 0 || n_cells > MAX_CELLS {
        return Err(invalid(
            "seeds",
            format!("the matrix holds {n_cells} runs; a study holds 1 to {MAX_CELLS}"),
        ));
    }
    let tests = req.tests.unwrap_or_default();
    let spec = StudySpec {
        name,
        preset: req.preset,
        algos,
        scenarios,
        seeds,
        first_seed,
        episodes,
        config: req.config,
        sweep: req.sweep,
        variants,
        tests,
        tags: req.tags,
    };
    spec.test_plan()?;
    let (cells, configs) = cells(&spec)?;
    Ok(StudyPlan { spec, cells, configs })
}

fn check_distinct<T: PartialEq>(field: &str, xs: &[T]) -> ApiResult<()> {
    if xs.is_empty() {
        return Err(invalid(field, "give at least one"));
    }
    for (i, x) in xs.iter().enumerate() {
        if xs[..i].contains(x) {
            return Err(invalid(format!("{field}[{i}]"), "given twice"));
        }
    }
    Ok(())
}

/// The fields the matrix itself sets; a sweep cannot vary them.
const MATRIX_FIELDS: [&str; 4] = ["algo", "scenario", "seed", "episodes"];

fn check_field(field: &str) -> ApiResult<()> {
    let ok = !field.is_empty()
        && field.len() <= 100
        && field.split('.').count() <= 6
        && field.split('.').all(|p| {
            !p.is_empty()
                && p.chars().all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_')
        });
    if !ok {
        return Err(invalid(
            format!("sweep.{field}"),
            "a field is a dotted path of lowercase names, such as td3.actor_lr",
        ));
    }
    if MATRIX_FIELDS.contains(&field) {
        return Err(invalid(
            format!("sweep.{field}"),
            "set by the study's matrix (algos, scenarios, seeds, episodes), not by a sweep",
        ));
    }
    Ok(())
}

/// The variants of a sweep, in a fixed order.
fn variants(sweep: &Sweep) -> ApiResult<Vec<Variant>> {
    let mut out: Vec<BTreeMap<String, Value>> = vec![BTreeMap::new()];
    match sweep {
        Sweep::Grid(grid) => {
            if grid.is_empty() || grid.len() > MAX_SWEEP_FIELDS {
                return Err(invalid("sweep.grid", format!("give 1 to {MAX_SWEEP_FIELDS} fields")));
            }
            for (field, values) in grid {
                check_field(field)?;
                if values.is_empty() {
                    return Err(invalid(format!("sweep.{field}"), "give at least one value"));
                }
                for (i, v) in values.iter().enumerate() {
                    if values[..i].contains(v) {
                        return Err(invalid(format!("sweep.{field}[{i}]"), "given twice"));
                    }
                }
                if out.len() * values.len() > MAX_VARIANTS {
                    return Err(invalid("sweep.grid", format!("at most {MAX_VARIANTS} variants")));
                }
                out = out
                    .into_iter()
                    .flat_map(|base| {
                        values.iter().map(move |v| {
                            let mut m = base.clone();
                            m.insert(field.clone(), v.clone());
                            m
                        })
                    })
                    .collect();
            }
        }
        Sweep::Random { fields, samples, seed } => {
            if fields.is_empty() || fields.len() > MAX_SWEEP_FIELDS {
                return Err(invalid(
                    "sweep.random.fields",
                    format!("give 1 to {MAX_SWEEP_FIELDS} fields"),
                ));
            }
            if !(1..=MAX_VARIANTS as u32).contains(samples) {
                return Err(invalid(
                    "sweep.random.samples",
                    format!("must be within [1, {MAX_VARIANTS}], got {samples}"),
                ));
            }
            for (field, r) in fields {
                check_field(field)?;
                let finite = r.min.is_finite() && r.max.is_finite();
                if !finite || r.min > r.max || (r.log && r.min <= 0.0) {
                    return Err(invalid(
                        format!("sweep.{field}"),
                        "needs finite min <= max (both > 0 with log)",
                    ));
                }
            }
            let mut rng = rand::rngs::StdRng::seed_from_u64(seed.unwrap_or(0));
            out = (0..*samples)
                .map(|_| {
                    fields.iter().map(|(field, r)| (field.clone(), draw(&mut rng, r))).collect()
                })
                .collect();
        }
    }
    Ok(out
        .into_iter()
        .map(|values| Variant {
            label: values.iter().map(|(k, v)| format!("{k}={v}")).collect::<Vec<_>>().join(", "),
            values,
        })
        .collect())
}

/// A value from `r`, rounded to 4 significant digits (or to an integer) so that its
/// label is the value itself.
fn draw(rng: &mut impl Rng, r: &SweepRange) -> Value {
    let u: f64 = rng.random();
    let x = if r.log {
        (r.min.ln() + u * (r.max.ln() - r.min.ln())).exp()
    } else {
        r.min + u * (r.max - r.min)
    };
    if r.integer {
        return Value::from(x.round().clamp(r.min.ceil(), r.max.floor()) as i64);
    }
    let x: f64 = format!("{x:.3e}").parse().unwrap_or(x);
    Value::from(x)
}

/// `value` set at the dotted `path` inside `config`, creating objects on the way.
fn set_path(config: &mut Map<String, Value>, path: &str, value: Value) {
    let mut parts = path.split('.').peekable();
    let mut node = config;
    while let Some(part) = parts.next() {
        if parts.peek().is_none() {
            node.insert(part.to_string(), value);
            return;
        }
        let slot = node.entry(part.to_string()).or_insert_with(|| Value::Object(Map::new()));
        if !slot.is_object() {
            *slot = Value::Object(Map::new());
        }
        let Value::Object(next) = slot else { return };
        node = next;
    }
}

fn cells(spec: &StudySpec) -> ApiResult<(Vec<NewStudyCell>, Vec<TrainConfig>)> {
    let base = match &spec.config {
        Value::Object(m) => m.clone(),
        _ => Map::new(),
    };
    let (mut out, mut configs) = (Vec::new(), Vec::new());
    for variant in &spec.variants {
        let variant_json = serde_json::to_string(&variant.values).unwrap_or_else(|_| "{}".into());
        let mut config = base.clone();
        for (field, value) in &variant.values {
            set_path(&mut config, field, value.clone());
        }
        for &algo in &spec.algos {
            for &scenario in &spec.scenarios {
                for seed in spec.first_seed..spec.first_seed + spec.seeds as u64 {
                    let mut c = config.clone();
                    c.insert("algo".into(), Value::from(algo.as_str()));
                    c.insert("scenario".into(), Value::from(scenario.as_str()));
                    c.insert("seed".into(), Value::from(seed));
                    if let Some(n) = spec.episodes {
                        c.insert("episodes".into(), Value::from(n));
                    }
                    let suffix = if variant.label.is_empty() {
                        String::new()
                    } else {
                        format!(" [{}]", variant.label)
                    };
                    let req = CreateRun {
                        name: Some(truncate(
                            &format!(
                                "{}: {} {} seed {seed}{suffix}",
                                spec.name,
                                algo.as_str(),
                                scenario.as_str()
                            ),
                            MAX_NAME_LEN,
                        )),
                        tags: spec.tags.clone(),
                        accepts_web_advice: false,
                        config: Value::Object(c),
                    };
                    let (run, cfg) =
                        validate_create(req).map_err(|e| match (e, variant.label.is_empty()) {
                            (crate::api::error::ApiError::Invalid { field, message }, false) => {
                                invalid(
                                    field,
                                    format!("in the variant {}: {message}", variant.label),
                                )
                            }
                            (e, _) => e,
                        })?;
                    out.push(NewStudyCell {
                        variant: variant.label.clone(),
                        variant_json: variant_json.clone(),
                        run,
                    });
                    configs.push(cfg);
                }
            }
        }
    }
    Ok((out, configs))
}

fn truncate(s: &str, max_chars: usize) -> String {
    s.chars().take(max_chars).collect()
}

#[cfg(test)]
mod tests {
    use serde_json::json;

    use super::*;

    fn req(v: Value) -> CreateStudy {
        serde_json::from_value(v).unwrap()
    }

    #[test]
    fn the_paper_preset_is_the_papers_matrix() {
        let p = plan(req(json!({"preset": "paper"}))).unwrap();
        assert_eq!(p.cells.len(), 4 * 2 * 10);
        assert_eq!(p.spec.name, "paper");
        let first = &p.cells[0].run;
        assert_eq!((first.algo.as_str(), first.scenario.as_str(), first.seed), ("td3", "a", 0));
        assert_eq!(first.episodes_total, 400);
        let last = &p.cells[79].run;
        assert_eq!((last.algo.as_str(), last.scenario.as_str(), last.seed), ("lcs", "b", 9));
        let plan = p.spec.test_plan().unwrap();
        assert_eq!((plan.speeds_mps.len(), plan.trials), (4, 100));
        // fields beside the preset override it
        let small =
            plan_ok(json!({"preset": "paper", "seeds": 2, "episodes": 5, "algos": ["lcs"]}));
        assert_eq!(small.cells.len(), 2 * 2);
        assert_eq!(small.cells[3].run.episodes_total, 5);
    }

    fn plan_ok(v: Value) -> StudyPlan {
        plan(req(v)).unwrap()
    }

    fn field_of(v: Value) -> String {
        match plan(req(v)) {
            Err(crate::api::error::ApiError::Invalid { field, .. }) => field,
            Err(e) => panic!("not a field error: {e}"),
            Ok(_) => panic!("accepted"),
        }
    }

    #[test]
    fn a_grid_sweep_makes_one_variant_per_combination() {
        let p = plan_ok(json!({
            "sweep": {"grid": {"td3.actor_lr": [0.001, 0.0003], "mctd3.mirror_probability": [0.0, 0.5]}},
            "seeds": 2,
        }));
        assert_eq!(p.spec.variants.len(), 4);
        assert_eq!(p.cells.len(), 8);
        assert_eq!(p.cells[0].variant, "mctd3.mirror_probability=0.0, td3.actor_lr=0.001");
        let cfg: Value = serde_json::from_str(&p.cells[0].run.config_json).unwrap();
        assert_eq!(cfg["td3"]["actor_lr"].as_f64().map(|x| x as f32), Some(0.001));
        assert_eq!(cfg["mctd3"]["mirror_probability"], 0.0);
        let cfg: Value = serde_json::from_str(&p.cells[7].run.config_json).unwrap();
        assert_eq!(cfg["mctd3"]["mirror_probability"], 0.5);
        assert_eq!(cfg["seed"], 1);
    }

    #[test]
    fn a_random_sweep_draws_within_its_ranges_and_repeats_for_a_seed() {
        let v = json!({"sweep": {"random": {"fields": {
            "td3.actor_lr": {"min": 1e-4, "max": 1e-2, "log": true},
            "td3.batch_size": {"min": 16, "max": 128, "integer": true}}, "samples": 5, "seed": 3}}});
        let a = plan_ok(v.clone());
        let b = plan_ok(v);
        assert_eq!(a.spec.variants, b.spec.variants);
        assert_eq!(a.cells.len(), 5);
        for var in &a.spec.variants {
            let lr = var.values["td3.actor_lr"].as_f64().unwrap();
            assert!((1e-4..=1e-2).contains(&lr), "{lr}");
            let bs = var.values["td3.batch_size"].as_i64().unwrap();
            assert!((16..=128).contains(&bs), "{bs}");
        }
    }

    #[test]
    fn bad_requests_name_their_field() {
        assert_eq!(field_of(json!({"seeds": 0})), "seeds");
        assert_eq!(field_of(json!({"algos": ["lcs", "lcs"]})), "algos[1]");
        assert_eq!(field_of(json!({"algos": []})), "algos");
        assert_eq!(field_of(json!({"sweep": {"grid": {"seed": [1, 2]}}})), "sweep.seed");
        assert_eq!(field_of(json!({"sweep": {"grid": {"TD3": [1]}}})), "sweep.TD3");
        assert_eq!(field_of(json!({"tests": {"trials": 0}})), "tests.trials");
        assert_eq!(field_of(json!({"tags": ["ok", ""]})), "tags[1]");
        assert_eq!(field_of(json!({"config": {"seed": -1}})), "config.seed");
        assert_eq!(field_of(json!({"episodes": 3, "config": {"episodes": -1}})), "config.episodes");
        assert_eq!(
            field_of(json!({"preset": "paper", "config": {"episodes": 5}})),
            "config.episodes"
        );
        assert_eq!(field_of(json!({"config": {"episodes": -1}})), "config.episodes");
        assert_eq!(field_of(json!({"tests": {"speeds_mps": [9.0]}})), "tests.speeds_mps[0]");
        assert_eq!(
            field_of(
                json!({"preset": "paper", "seeds": 100, "sweep": {"grid": {"td3.actor_lr": [0.1, 0.2]}}})
            ),
            "seeds"
        );
        // a value the config refuses, named inside the run's config
        let e = plan(req(json!({"sweep": {"grid": {"td3.batch_size": [64, -5]}}}))).err().unwrap();
        let text = e.to_string();
        assert!(text.starts_with("config.td3.batch_size"), "{text}");
        assert!(text.contains("td3.batch_size=-5"), "{text}");
        assert!(serde_json::from_value::<CreateStudy>(json!({"nope": 1})).is_err());
    }
}
