//! Storage round trips against a real SQLite file and a real PostgreSQL server: every test
//! but the SQLite-only ones runs on both engines (`on_both_engines!`). Without
//! `LANDING_LAB_TEST_POSTGRES` (`scripts/test.sh` sets it) the PostgreSQL half says it is
//! skipped.

use landing_db::{
    parse_version, scratch, CheckpointKind, CheckpointSource, DatabaseUrl, Db, DbError, Engine,
    JobTable, NewRecording, NewRun, NewStudyCell, RecordingId, RecordingKind, RunErrorKind,
    RunFilter, RunStatus, RunUpdate, StudyStatus, ValidationFigures, MIN_SQLITE_VERSION,
};

/// `mod $test { sqlite(), postgres() }`, each calling `$test(url)` with a fresh database.
macro_rules! on_both_engines {
    ($($test:ident),+ $(,)?) => {$(
        mod $test {
            #[tokio::test]
            async fn sqlite() {
                let url = landing_db::scratch::sqlite(stringify!($test));
                super::$test(url.clone()).await;
                landing_db::scratch::discard(&url).await.unwrap();
            }
            #[tokio::test]
            async fn postgres() {
                match landing_db::scratch::postgres(stringify!($test)).await.unwrap() {
                    Some(url) => {
                        super::$test(url.clone()).await;
                        landing_db::scratch::discard(&url).await.unwrap();
                    }
                    None => eprintln!(
                        "skipped: {} is not set (scripts/test.sh starts a server and sets it)",
                        landing_db::scratch::TEST_POSTGRES_ENV
                    ),
                }
            }
        }
    )+};
}

on_both_engines!(
    a_run_failed_for_a_storage_fault_is_requeued_once,
    runs_episodes_checkpoints_round_trip,
    a_run_is_edited_and_found_by_its_text,
    a_study_stores_its_runs_and_follows_their_tests,
    a_database_at_a_newer_migration_is_refused,
    jobs_are_claimed_once_renewed_released_and_taken_over_after_their_lease,
);

/// A recording id named after `name` (its bytes, up to 12).
fn rid(name: &str) -> RecordingId {
    let mut bits = [0u8; 12];
    for (b, c) in bits.iter_mut().zip(name.bytes()) {
        *b = c;
    }
    RecordingId::from_bits(bits)
}

fn new_run(algo: &str, tags: &[&str]) -> NewRun {
    NewRun {
        name: format!("{algo} run"),
        algo: algo.into(),
        scenario: "b".into(),
        seed: 7,
        config_json: r#"{"episodes": 3}"#.into(),
        episodes_total: 3,
        accepts_web_advice: true,
        tags: tags.iter().map(|t| t.to_string()).collect(),
    }
}

#[tokio::test]
async fn opens_with_wal_and_a_recent_sqlite() {
    let DatabaseUrl::Sqlite(path) = scratch::sqlite("open") else { unreachable!() };
    let db = Db::open(&path).await.unwrap();
    assert_eq!(db.engine(), Engine::Sqlite);
    let v = db.sqlite_version().await.unwrap();
    assert!(parse_version(&v).unwrap() >= MIN_SQLITE_VERSION, "bundled SQLite {v} is too old");
    assert_eq!(db.journal_mode().await.unwrap(), "wal");
    // FULL (2), set on each new connection of the pool.
    assert_eq!(db.synchronous().await.unwrap(), 2);
    assert_eq!(db.integrity_check().await.unwrap(), "ok");
    drop(db);
    scratch::discard(&DatabaseUrl::Sqlite(path)).await.unwrap();
}

#[tokio::test]
async fn sqlite_only_checks_say_so_on_postgres() {
    let Some(url) = scratch::postgres("sqlite_only").await.unwrap() else {
        eprintln!("skipped: {} is not set", scratch::TEST_POSTGRES_ENV);
        return;
    };
    let db = Db::connect(&url).await.unwrap();
    assert_eq!(db.engine(), Engine::Postgres);
    let err = db.integrity_check().await.unwrap_err();
    assert!(matches!(err, DbError::NotSqlite { .. }), "{err:?}");
    assert!(err.to_string().contains("this database is postgres"), "{err}");
}

#[tokio::test]
async fn an_unreachable_server_is_a_clear_error_not_a_hang() {
    // Port 9 (discard) on loopback: nothing listens there.
    let url: DatabaseUrl = "postgres://lab@127.0.0.1:9/landing".parse().unwrap();
    let started = std::time::Instant::now();
    let err = Db::connect(&url).await.unwrap_err();
    assert!(err.is_storage_fault(), "{err:?}");
    assert!(started.elapsed() < std::time::Duration::from_secs(15), "{:?}", started.elapsed());
    assert!(err.to_string().contains("refused"), "the reason, not a pool timeout: {err}");
}

async fn a_database_at_a_newer_migration_is_refused(url: DatabaseUrl) {
    let db = Db::connect(&url).await.unwrap();
    db.insert_run(&new_run("td3", &[])).await.unwrap();
    db.close().await;
    landing_db::scratch::stamp_future_migration(&url, 99).await.unwrap();
    let err = Db::connect(&url).await.unwrap_err();
    assert!(matches!(err, DbError::NewerSchema { version: 99, .. }), "{err:?}");
    assert!(err.to_string().contains("migration 99, newer than this build knows (8)"), "{err}");
}

async fn a_run_failed_for_a_storage_fault_is_requeued_once(url: DatabaseUrl) {
    let db = Db::connect(&url).await.unwrap();
    let run = db.insert_run(&new_run("td3", &[])).await.unwrap();
    assert_eq!(run.error_kind, None);
    assert!(!db.requeue_after_storage_fault(run.id).await.unwrap(), "a queued run is not failed");
    db.set_run_failed(run.id, "database or disk is full", Some(RunErrorKind::Storage))
        .await
        .unwrap();
    let failed = db.get_run(run.id).await.unwrap().unwrap();
    assert_eq!(
        (failed.status, failed.error_kind),
        (RunStatus::Failed, Some(RunErrorKind::Storage))
    );
    assert!(failed.finished_at.is_some());
    assert!(db.requeue_after_storage_fault(run.id).await.unwrap());
    assert!(!db.requeue_after_storage_fault(run.id).await.unwrap(), "only once");
    let queued = db.get_run(run.id).await.unwrap().unwrap();
    assert_eq!((queued.status, queued.error_kind, queued.error), (RunStatus::Queued, None, None));
    assert_eq!(queued.finished_at, None);
    // Any other failure is not resumable, and a later status clears the kind.
    db.set_run_failed(run.id, "bad config", None).await.unwrap();
    assert!(!db.requeue_after_storage_fault(run.id).await.unwrap());
    db.set_run_failed(run.id, "disk full", Some(RunErrorKind::Storage)).await.unwrap();
    db.set_run_status(run.id, RunStatus::Cancelled, None).await.unwrap();
    assert_eq!(db.get_run(run.id).await.unwrap().unwrap().error_kind, None);
}

async fn runs_episodes_checkpoints_round_trip(url: DatabaseUrl) {
    let db = Db::connect(&url).await.unwrap();
    let a = db.insert_run(&new_run("td3", &["baseline", "paper"])).await.unwrap();
    let b = db.insert_run(&new_run("lcs", &["paper"])).await.unwrap();
    assert_eq!(a.status, RunStatus::Queued);
    assert_eq!(a.tags, vec!["baseline", "paper"]);

    let (all, total) = db.list_runs(&RunFilter { limit: 10, ..Default::default() }).await.unwrap();
    assert_eq!(total, 2);
    assert_eq!(all[0].id, b.id, "newest first");
    let (only, total) = db
        .list_runs(&RunFilter { tag: Some("baseline".into()), limit: 10, ..Default::default() })
        .await
        .unwrap();
    assert_eq!((only.len(), total), (1, 1));
    let (only, _) = db
        .list_runs(&RunFilter { algo: Some("lcs".into()), limit: 10, ..Default::default() })
        .await
        .unwrap();
    assert_eq!(only[0].id, b.id);
    let (page, total) =
        db.list_runs(&RunFilter { limit: 1, offset: 1, ..Default::default() }).await.unwrap();
    assert_eq!((page[0].id, total), (a.id, 2));

    db.set_run_status(a.id, RunStatus::Running, None).await.unwrap();
    let training = |i: u32, id: &str, hash: &str| NewRecording {
        id: rid(id),
        run_id: Some(a.id),
        kind: RecordingKind::Training,
        seed: 100 + i as u64,
        sim_config_json: "{}".into(),
        policy_checkpoint_id: None,
        actions_json: "[[0.1, 0.0, -0.5], [0.0, 0.0, -0.5]]".into(),
        final_state_hash: hash.into(),
        outcome: Some("landed".into()),
        episode_idx: Some(i),
        evaluation_id: None,
    };
    for i in 0..3 {
        let r = training(i, &format!("train{i}"), "0000");
        db.insert_episode(
            a.id,
            i,
            i as f64 * 1.5,
            i == 2,
            &format!(r#"{{"episode": {i}}}"#),
            Some(&r),
        )
        .await
        .unwrap();
    }
    // Re-storing an episode (a resumed run recomputing it) replaces it and its
    // recording, which keeps its id; the counter does not move back.
    let again = training(1, "other-id", "1111");
    let kept =
        db.insert_episode(a.id, 1, 1.5, false, r#"{"episode": 1}"#, Some(&again)).await.unwrap();
    assert_eq!(kept, Some(rid("train1")));
    let rec = db.get_recording(&rid("train1")).await.unwrap().unwrap();
    assert_eq!((rec.final_state_hash.as_str(), rec.episode_idx), ("1111", Some(1)));
    assert!(db.get_recording(&rid("other-id")).await.unwrap().is_none());
    let run = db.get_run(a.id).await.unwrap().unwrap();
    assert_eq!(run.episodes_done, 3);
    assert!(
        (run.recent_success_rate.unwrap() - 1.0 / 3.0).abs() < 1e-9,
        "{:?}",
        run.recent_success_rate
    );
    assert_eq!(db.get_run(b.id).await.unwrap().unwrap().recent_success_rate, None);
    assert!(run.started_at.is_some());
    let eps = db.list_episodes(a.id, 1, 10).await.unwrap();
    assert_eq!(eps.len(), 2);
    assert_eq!(eps[1].metrics["episode"], 2);
    assert_eq!(eps[0].recording_id, Some(rid("train1")));

    let c1 = db.insert_checkpoint(a.id, 1, CheckpointKind::TrainerState, b"state-1").await.unwrap();
    let c2 = db.insert_checkpoint(a.id, 2, CheckpointKind::TrainerState, b"state-2").await.unwrap();
    db.insert_checkpoint(a.id, 2, CheckpointKind::Policy, b"policy").await.unwrap();
    let (meta, bytes) =
        db.latest_checkpoint(a.id, CheckpointKind::TrainerState).await.unwrap().unwrap();
    assert_eq!((meta.id, bytes.as_slice()), (c2, &b"state-2"[..]));
    assert!(db.get_checkpoint(c1).await.unwrap().is_none(), "older trainer states are pruned");
    assert_eq!(db.list_checkpoints(a.id, Some(CheckpointKind::Policy)).await.unwrap().len(), 1);

    // validation's best policies: listed with their figures, never "the latest"
    assert!(db.validation_policy(a.id).await.unwrap().is_none());
    let figures =
        ValidationFigures { episodes: 1, success_rate: 0.75, landing_distance_m: Some(0.04) };
    db.insert_validation_policy(a.id, figures, b"best-1").await.unwrap();
    let best = db
        .insert_validation_policy(a.id, ValidationFigures { episodes: 2, ..figures }, b"best-2")
        .await
        .unwrap();
    let (latest, bytes) =
        db.latest_checkpoint(a.id, CheckpointKind::Policy).await.unwrap().unwrap();
    assert_eq!((latest.source, bytes.as_slice()), (CheckpointSource::Periodic, &b"policy"[..]));
    let current = db.validation_policy(a.id).await.unwrap().unwrap();
    assert_eq!((current.id, current.episode_idx, current.kind), (best, 2, CheckpointKind::Policy));
    assert_eq!(
        (current.validation_success_rate, current.validation_landing_distance_m),
        (Some(0.75), Some(0.04))
    );
    let policies = db.list_checkpoints(a.id, Some(CheckpointKind::Policy)).await.unwrap();
    assert_eq!(
        policies.iter().map(|c| c.source).collect::<Vec<_>>(),
        [CheckpointSource::Periodic, CheckpointSource::Validation, CheckpointSource::Validation]
    );
    assert_eq!(db.get_checkpoint(best).await.unwrap().unwrap().1, b"best-2");

    let e = db.insert_evaluation(Some(a.id), None, r#"{"trials": 5}"#).await.unwrap();
    let trials: Vec<NewRecording> = (0..2)
        .map(|i| NewRecording {
            kind: RecordingKind::Evaluation,
            evaluation_id: Some(e),
            ..training(i, &format!("eval{i}"), "2222")
        })
        .collect();
    db.complete_evaluation(e, r#"{"mean_success_rate": 0.5}"#, &trials).await.unwrap();
    let ev = db.get_evaluation(e).await.unwrap().unwrap();
    assert_eq!(ev.report.unwrap()["mean_success_rate"], 0.5);
    let listed = db.list_evaluation_recordings(e).await.unwrap();
    assert_eq!(
        listed.iter().map(|r| (r.id.clone(), r.steps)).collect::<Vec<_>>(),
        [(rid("eval0"), 2), (rid("eval1"), 2)]
    );

    db.insert_recording(&NewRecording {
        id: rid("abc123"),
        run_id: Some(a.id),
        kind: RecordingKind::Live,
        seed: 3,
        sim_config_json: "{}".into(),
        policy_checkpoint_id: None,
        actions_json: "[[0.1, 0.0, -0.5]]".into(),
        final_state_hash: "00ff".into(),
        outcome: Some("landed".into()),
        episode_idx: None,
        evaluation_id: None,
    })
    .await
    .unwrap();
    assert_eq!(db.get_recording(&rid("abc123")).await.unwrap().unwrap().seed, 3);
    let first =
        db.insert_advice(a.id, Some(&rid("abc123")), 12, true, None, Some("[1]")).await.unwrap();
    db.insert_advice(a.id, None, 0, false, Some("hash mismatch"), None).await.unwrap();
    let second =
        db.insert_advice(a.id, Some(&rid("abc123")), 4, true, None, Some("[2]")).await.unwrap();
    let third =
        db.insert_advice(a.id, Some(&rid("abc123")), 5, true, None, Some("[3]")).await.unwrap();
    assert_eq!(db.advice_counts(a.id).await.unwrap(), (3, 1));
    assert_eq!(db.advice_pending(a.id).await.unwrap(), 3);
    // Taken in by the trainer after 7 and 2 episodes; the third not yet.
    db.set_advice_fed(&[first], 7).await.unwrap();
    db.set_advice_fed(&[second], 2).await.unwrap();
    assert_eq!(db.advice_pending(a.id).await.unwrap(), 1);
    let feed = |from| {
        let db = db.clone();
        async move {
            db.advice_to_feed(a.id, from)
                .await
                .unwrap()
                .into_iter()
                .map(|s| (s.id, s.fed_before_episode, s.transitions_json))
                .collect::<Vec<_>>()
        }
    };
    // A trainer resumed after 0 episodes takes all in again, in the order they were fed, the unfed one last;
    // resumed after 5, only what was fed at or after 5.
    assert_eq!(
        feed(0).await,
        vec![
            (second, Some(2), "[2]".into()),
            (first, Some(7), "[1]".into()),
            (third, None, "[3]".into())
        ]
    );
    assert_eq!(feed(5).await, vec![(first, Some(7), "[1]".into()), (third, None, "[3]".into())]);

    // Survives a reopen; delete cascades.
    db.close().await;
    let db = Db::connect(&url).await.unwrap();
    assert_eq!(db.count_episodes(a.id).await.unwrap(), 3);
    assert!(db.delete_run(a.id).await.unwrap());
    assert_eq!(db.count_episodes(a.id).await.unwrap(), 0);
    assert!(db.get_recording(&rid("abc123")).await.unwrap().is_none());
    assert!(!db.delete_run(a.id).await.unwrap());
}

async fn a_run_is_edited_and_found_by_its_text(url: DatabaseUrl) {
    let db = Db::connect(&url).await.unwrap();
    let a = db.insert_run(&new_run("td3", &["old"])).await.unwrap();
    let b = db.insert_run(&new_run("lcs", &[])).await.unwrap();
    assert_eq!(a.notes, "");
    let edited = db
        .update_run(
            a.id,
            &RunUpdate {
                name: Some("Gusty Sweep".into()),
                notes: Some("wind 1.2 m/s, see the hard suite".into()),
                tags: Some(vec!["sweep".into(), "gusts".into()]),
            },
        )
        .await
        .unwrap()
        .unwrap();
    assert_eq!(edited.name, "Gusty Sweep");
    assert_eq!(edited.tags, vec!["gusts", "sweep"]);
    // A partial edit leaves the other fields be.
    let renamed = db
        .update_run(a.id, &RunUpdate { name: Some("gusty sweep 2".into()), ..Default::default() })
        .await
        .unwrap()
        .unwrap();
    assert_eq!((renamed.notes.as_str(), renamed.tags.len()), (edited.notes.as_str(), 2));
    assert!(db.update_run(b.id + 100, &RunUpdate::default()).await.unwrap().is_none());
    // A filter with a NUL character matches nothing on either engine, and is no error.
    let nul = RunFilter {
        tag: Some("\0".into()),
        text: Some("a\0".into()),
        limit: 10,
        ..Default::default()
    };
    assert_eq!(db.list_runs(&nul).await.unwrap().1, 0);

    let find = |text: &str, tag: Option<&str>| {
        let f = RunFilter {
            text: Some(text.into()),
            tag: tag.map(Into::into),
            limit: 10,
            ..Default::default()
        };
        let db = db.clone();
        async move { db.list_runs(&f).await.unwrap().0.iter().map(|r| r.id).collect::<Vec<_>>() }
    };
    assert_eq!(find("SWEEP", None).await, [a.id], "name, any case");
    assert_eq!(find("hard suite", None).await, [a.id], "notes");
    assert_eq!(find("run", None).await, [b.id], "the other's default name");
    assert_eq!(find("sweep", Some("gusts")).await, [a.id]);
    assert!(find("sweep", Some("old")).await.is_empty(), "the old tag is gone");
    assert!(find("%", None).await.is_empty(), "no LIKE wildcards");
    assert!(find("_", None).await.is_empty(), "no LIKE wildcards");
    db.close().await;
    let db = Db::connect(&url).await.unwrap();
    assert_eq!(db.get_run(a.id).await.unwrap().unwrap().notes, edited.notes, "stored");
}

async fn a_study_stores_its_runs_and_follows_their_tests(url: DatabaseUrl) {
    let db = Db::connect(&url).await.unwrap();
    let cells: Vec<NewStudyCell> = ["td3", "lcs", "lcs"]
        .iter()
        .enumerate()
        .map(|(i, algo)| NewStudyCell {
            variant: if i == 2 { "td3.actor_lr=0.001".into() } else { String::new() },
            variant_json: if i == 2 { r#"{"td3.actor_lr":0.001}"#.into() } else { "{}".into() },
            run: new_run(algo, &["study"]),
        })
        .collect();
    let (id, run_ids) = db.insert_study("paper", r#"{"episodes": 3}"#, &cells).await.unwrap();
    assert_eq!(run_ids.len(), 3);
    assert_eq!(db.study_of_run(run_ids[1]).await.unwrap(), Some(id));
    let study = db.get_study(id).await.unwrap().unwrap();
    assert_eq!(
        (study.status, study.cells_total, study.cells_trained),
        (StudyStatus::Running, 3, 0)
    );
    let listed = db.study_cells(id).await.unwrap();
    assert_eq!(listed[2].variant, "td3.actor_lr=0.001");
    assert_eq!(listed[2].variant_values["td3.actor_lr"], 0.001);
    assert_eq!(listed[0].algo.as_deref(), Some("td3"));
    assert!(!listed[0].has_ended());

    // cell 0: trained and tested; cell 1: its run failed; cell 2: trained, its test running
    db.set_run_status(run_ids[0], RunStatus::Completed, None).await.unwrap();
    db.set_run_status(run_ids[1], RunStatus::Failed, Some("boom")).await.unwrap();
    db.set_run_status(run_ids[2], RunStatus::Completed, None).await.unwrap();
    let e0 = db.insert_evaluation(Some(run_ids[0]), None, "{}").await.unwrap();
    db.set_evaluation_status(
        e0,
        RunStatus::Completed,
        Some(r#"{"mean_success_rate": 0.75}"#),
        None,
    )
    .await
    .unwrap();
    db.set_cell_evaluation(id, 0, e0).await.unwrap();
    let e2 = db.insert_evaluation(Some(run_ids[2]), None, "{}").await.unwrap();
    db.set_cell_evaluation(id, 2, e2).await.unwrap();
    let listed = db.study_cells(id).await.unwrap();
    assert_eq!(listed[0].mean_success_rate, Some(0.75));
    assert!(listed[0].has_ended() && !listed[0].has_failed());
    assert!(listed[1].has_ended() && listed[1].has_failed());
    assert!(!listed[2].has_ended(), "a queued test is still to come");
    let study = db.get_study(id).await.unwrap().unwrap();
    assert_eq!((study.cells_trained, study.cells_tested, study.cells_failed), (2, 1, 1));

    let (train_s, test_s) = db.study_job_seconds(id).await.unwrap();
    assert!(train_s >= 0.0 && test_s >= 0.0, "{train_s} {test_s}");
    assert!(db.finish_study(id, StudyStatus::Completed).await.unwrap());
    assert!(!db.finish_study(id, StudyStatus::Cancelled).await.unwrap(), "only once");
    assert_eq!(db.studies_with_status(StudyStatus::Running).await.unwrap(), Vec::<i64>::new());
    assert!(db.get_study(id).await.unwrap().unwrap().finished_at.is_some());

    // a deleted run leaves its cell ended, without a run
    db.delete_run(run_ids[2]).await.unwrap();
    let listed = db.study_cells(id).await.unwrap();
    assert_eq!((listed[2].run_id, listed[2].has_failed()), (None, true));
    assert!(db.delete_study(id, true).await.unwrap());
    assert!(db.get_run(run_ids[0]).await.unwrap().is_none(), "the study's runs went with it");
    assert!(db.get_study(id).await.unwrap().is_none());
}

async fn jobs_are_claimed_once_renewed_released_and_taken_over_after_their_lease(url: DatabaseUrl) {
    use std::time::Duration;
    let db = Db::connect(&url).await.unwrap();
    let a = db.insert_run(&new_run("td3", &[])).await.unwrap().id;
    let b = db.insert_run(&new_run("lcs", &[])).await.unwrap().id;
    let c = db.insert_run(&new_run("lcs", &[])).await.unwrap().id;
    let long = Duration::from_secs(60);
    // Oldest first, never the same one twice, skipping what a worker cannot run.
    assert_eq!(db.claim_job(JobTable::Run, "w1", long, &[]).await.unwrap(), Some(a));
    assert_eq!(db.claim_job(JobTable::Run, "w2", long, &[b]).await.unwrap(), Some(c));
    assert_eq!(db.claim_job(JobTable::Run, "w2", long, &[b]).await.unwrap(), None);
    assert_eq!(db.claim_holder(JobTable::Run, a).await.unwrap().as_deref(), Some("w1"));
    // Renewal: held, cancelled, or lost. A run cancelled after its claim is not brought
    // back when its job begins.
    db.set_run_status(c, RunStatus::Cancelled, None).await.unwrap();
    assert!(!db.set_run_running(c).await.unwrap());
    assert_eq!(db.get_run(c).await.unwrap().unwrap().status, RunStatus::Cancelled);
    assert!(db.set_run_running(a).await.unwrap(), "a queued run starts");
    let started = db.get_run(a).await.unwrap().unwrap();
    assert_eq!(started.status, RunStatus::Running);
    assert!(started.started_at.is_some() && started.finished_at.is_none());
    let r = db.renew_claims(JobTable::Run, "w2", &[c, a], long).await.unwrap();
    assert_eq!((r.held, r.cancelled), (vec![], vec![c]), "a is w1's");
    // A lease that runs out frees the job for another worker.
    assert_eq!(db.claim_job(JobTable::Run, "w3", Duration::ZERO, &[]).await.unwrap(), Some(b));
    tokio::time::sleep(Duration::from_millis(20)).await;
    assert_eq!(db.claim_job(JobTable::Run, "w4", long, &[]).await.unwrap(), Some(b));
    let r = db.renew_claims(JobTable::Run, "w3", &[b], long).await.unwrap();
    assert_eq!((r.held.len(), r.cancelled.len()), (0, 0), "w3 lost b to w4");
    // Release: only by the holder; a finished run is claimed by no one.
    assert!(!db.release_claim(JobTable::Run, "w3", b).await.unwrap());
    assert!(db.release_claim(JobTable::Run, "w4", b).await.unwrap());
    assert_eq!(db.claim_holder(JobTable::Run, b).await.unwrap(), None);
    db.set_run_status(b, RunStatus::Completed, None).await.unwrap();
    assert!(db.release_claim(JobTable::Run, "w1", a).await.unwrap());
    db.set_run_status(a, RunStatus::Completed, None).await.unwrap();
    assert_eq!(db.claim_job(JobTable::Run, "w5", long, &[]).await.unwrap(), None);
    // Evaluations the same way.
    let e = db.insert_evaluation(Some(a), None, "{}").await.unwrap();
    assert_eq!(db.claim_job(JobTable::Evaluation, "w1", long, &[]).await.unwrap(), Some(e));
    assert_eq!(db.claim_job(JobTable::Evaluation, "w2", long, &[]).await.unwrap(), None);
}
