//! `landing-lab study`: launches a study (the paper's matrix, or a JSON spec) on the
//! server's job runner, serves the dashboard while it runs, and writes its report.
//! The options become the fields of `POST /api/studies`'s body, so the command and the
//! API accept and refuse the same studies.

use anyhow::Context;
use serde_json::{json, Map, Value};

use crate::cli::{StudyArgs, StudyRunArgs, StudyWhat};
use crate::serve::{run_with, StudyTask};
use crate::studies::plan::CreateStudy;

pub fn run(args: StudyArgs) -> anyhow::Result<()> {
    let (create, run) = match args.what {
        StudyWhat::Paper(run) => (Some(request(json!({"preset": "paper"}), &run)?), run),
        StudyWhat::Run { spec, run } => {
            let text = std::fs::read_to_string(&spec)
                .with_context(|| format!("cannot read --spec {}", spec.display()))?;
            let value: Value = serde_json::from_str(&text)
                .with_context(|| format!("--spec {} is not JSON", spec.display()))?;
            (Some(request(value, &run)?), run)
        }
        StudyWhat::Resume(run) => (None, run),
    };
    let task = StudyTask {
        create,
        report_md: run.report_md,
        report_html: run.report_html,
        keep_serving: run.keep_serving,
    };
    run_with(run.serve, Some(task))
}

/// `base` (a study's JSON) with the options laid over it, parsed as the API parses it.
fn request(base: Value, run: &StudyRunArgs) -> anyhow::Result<CreateStudy> {
    let Value::Object(mut body) = base else {
        anyhow::bail!("a study's JSON must be an object");
    };
    let mut set = |k: &str, v: Option<Value>| {
        if let Some(v) = v {
            body.insert(k.to_string(), v);
        }
    };
    set("name", run.name.clone().map(Value::from));
    set("algos", run.algos.clone().map(Value::from));
    set("scenarios", run.scenarios.clone().map(Value::from));
    set("seeds", run.seeds.map(Value::from));
    set("episodes", run.episodes.map(Value::from));
    if let Some(trials) = run.trials {
        let tests = body.entry("tests").or_insert_with(|| Value::Object(Map::new()));
        if let Value::Object(t) = tests {
            t.insert("trials".into(), Value::from(trials));
        }
    }
    if let Some(p) = &run.perception {
        let config = body.entry("config").or_insert_with(|| Value::Object(Map::new()));
        if let Value::Object(c) = config {
            c.insert("perception".into(), Value::from(p.as_str()));
        }
    }
    serde_path_to_error::deserialize(Value::Object(body)).map_err(|e| {
        let path = e.path().to_string();
        anyhow::anyhow!("{path}: {}", crate::serde_message::for_people(&e.into_inner().to_string()))
    })
}
