//! `landing-lab worker`: runs the training runs and evaluations queued in a shared
//! PostgreSQL store, on whatever machine it is started, beside any number of others. It is
//! stateless: everything it needs and writes is in the store, which is also the only thing
//! it shares with the server and the other workers (no protocol of its own).
//!
//! It claims a job (`Db::claim_job`: the oldest queued one, or one whose worker's lease has
//! expired), runs it with the server's own job runner, renews its leases every third of the
//! lease, and clears a claim when the job is done (a run that failed for a storage fault,
//! such as a lost connection to the server, is first queued again, a few times). A run taken over from a worker that died
//! resumes from its last trainer state; training's determinism makes the recomputed episodes
//! the stored ones. A run cancelled through the API is stopped at its next renewal; a run
//! whose claim another worker holds now (this one stalled past its lease) is stopped without
//! writing anything more. On SIGTERM or Ctrl-C it takes no new job, gives its runs back
//! (stopped at an episode boundary, their claims cleared, so another worker resumes them at
//! once), lets its evaluations finish, and exits.

use std::collections::HashMap;
use std::time::Duration;

use anyhow::{bail, Context};
use landing_db::{CheckpointKind, DatabaseUrl, Db, JobTable, RunErrorKind, RunStatus};
use tokio::task::JoinHandle;

use crate::cli::WorkerArgs;
use crate::jobs::Jobs;

pub fn run(args: WorkerArgs) -> anyhow::Result<()> {
    if !(args.poll_s.is_finite() && (0.05..=60.0).contains(&args.poll_s)) {
        bail!("--poll-s must be within [0.05, 60]");
    }
    if let Some(name) = &args.name {
        if name.trim().is_empty() || name.len() > 200 {
            bail!("--name must be 1 to 200 characters");
        }
    }
    if let DatabaseUrl::Sqlite(_) = args.database {
        bail!(
            "a worker shares a PostgreSQL store with the server and other workers: give \
             --database postgres://...; a SQLite file belongs to the one server that runs its jobs"
        );
    }
    crate::serve::init_logging();
    let rt = tokio::runtime::Builder::new_multi_thread().enable_all().build()?;
    rt.block_on(work(args))
}

/// This machine's name and the process id.
fn default_name() -> String {
    let host = std::fs::read_to_string("/proc/sys/kernel/hostname")
        .ok()
        .map(|h| h.trim().to_string())
        .filter(|h| !h.is_empty())
        .unwrap_or_else(|| "worker".to_string());
    format!("{host}:{}", std::process::id())
}

struct Running {
    handle: JoinHandle<()>,
}

async fn work(args: WorkerArgs) -> anyhow::Result<()> {
    let db = Db::connect(&args.database)
        .await
        .with_context(|| format!("cannot open the store {}", args.database))?;
    let name = args.name.clone().unwrap_or_else(default_name);
    let jobs = Jobs::for_worker(db.clone(), args.max_jobs, args.checkpoint_every);
    let lease = Duration::from_secs(args.lease_s);
    println!(
        "worker {name}: running up to {} jobs from {} (lease {} s)",
        args.max_jobs, args.database, args.lease_s
    );
    let mut running: HashMap<(JobTable, i64), Running> = HashMap::new();
    let mut storage_retries: HashMap<i64, u32> = HashMap::new();
    // Runs whose stored config this build cannot read (a newer build's): left to others.
    let mut cannot_run: Vec<i64> = Vec::new();
    let mut poll = tokio::time::interval(Duration::from_secs_f64(args.poll_s));
    let mut heartbeat = tokio::time::interval(lease / 3);
    let shutdown = crate::serve::shutdown_signal();
    tokio::pin!(shutdown);
    loop {
        tokio::select! {
            _ = &mut shutdown => break,
            _ = heartbeat.tick() => renew(&db, &jobs, &name, &running, lease).await,
            _ = poll.tick() => {
                reap(&db, &name, &mut running, &mut storage_retries).await;
                while running.len() < args.max_jobs {
                    match claim(&db, &jobs, &name, lease, &mut cannot_run).await {
                        Ok(Some((key, handle))) => {
                            running.insert(key, Running { handle });
                        }
                        Ok(None) => break,
                        Err(e) => {
                            tracing::warn!("cannot claim a job: {e:#}");
                            break;
                        }
                    }
                }
            }
        }
    }
    tracing::info!("stopping: giving back {} job(s)", running.len());
    for (table, id) in running.keys() {
        if *table == JobTable::Run {
            jobs.abandon(*id);
        }
    }
    for ((table, id), job) in running.drain() {
        let _ = job.handle.await;
        if let Err(e) = db.release_claim(table, &name, id).await {
            tracing::warn!("cannot give back {table:?} {id}: {e}");
        }
    }
    println!("worker {name}: stopped");
    Ok(())
}

/// How many times one worker puts a run that failed for a storage fault (a lost connection,
/// the server's disk full) back in the queue; after that it waits for
/// `POST /api/runs/{id}/resume` or a server's start.
const STORAGE_RETRIES: u32 = 3;

/// Clears the claims of the jobs that ended. A run that failed for a storage fault goes back
/// to the queue (a few times), to be resumed from its last trainer state by whichever worker
/// claims it next.
async fn reap(
    db: &Db,
    name: &str,
    running: &mut HashMap<(JobTable, i64), Running>,
    retries: &mut HashMap<i64, u32>,
) {
    let done: Vec<(JobTable, i64)> =
        running.iter().filter(|(_, r)| r.handle.is_finished()).map(|(k, _)| *k).collect();
    for (table, id) in done {
        running.remove(&(table, id));
        if table == JobTable::Run {
            retry_after_storage_fault(db, id, retries).await;
        }
        if let Err(e) = db.release_claim(table, name, id).await {
            tracing::warn!("cannot clear the claim on {table:?} {id}: {e}");
        }
    }
}

async fn retry_after_storage_fault(db: &Db, id: i64, retries: &mut HashMap<i64, u32>) {
    let Ok(Some(run)) = db.get_run(id).await else { return };
    if run.status != RunStatus::Failed || run.error_kind != Some(RunErrorKind::Storage) {
        return;
    }
    let tries = retries.entry(id).or_insert(0);
    if *tries >= STORAGE_RETRIES {
        tracing::warn!("run {id}: failed for a storage fault {tries} times here; left failed");
        return;
    }
    *tries += 1;
    match db.requeue_after_storage_fault(id).await {
        Ok(true) => tracing::warn!(
            "run {id}: failed for a storage fault ({}); queued again to resume from its last checkpoint",
            run.error.as_deref().unwrap_or("")
        ),
        Ok(false) => {}
        Err(e) => tracing::warn!("run {id}: cannot queue it again yet: {e}"),
    }
}

/// Renews the leases of the running jobs; stops the runs cancelled meanwhile, and those
/// whose claim this worker lost (without writing anything more).
async fn renew(
    db: &Db,
    jobs: &Jobs,
    name: &str,
    running: &HashMap<(JobTable, i64), Running>,
    lease: Duration,
) {
    for table in [JobTable::Run, JobTable::Evaluation] {
        let ids: Vec<i64> =
            running.keys().filter(|(t, _)| *t == table).map(|(_, id)| *id).collect();
        if ids.is_empty() {
            continue;
        }
        match db.renew_claims(table, name, &ids, lease).await {
            Ok(renewal) => {
                if table != JobTable::Run {
                    continue;
                }
                for id in &renewal.cancelled {
                    jobs.cancel(*id);
                }
                for id in ids
                    .iter()
                    .filter(|id| !renewal.held.contains(id) && !renewal.cancelled.contains(id))
                {
                    tracing::warn!("run {id}: this worker's claim was lost; stopping its job");
                    jobs.abandon(*id);
                }
            }
            // Not yet lost: the lease runs on; the next renewal tries again.
            Err(e) => tracing::warn!("cannot renew the leases: {e}"),
        }
    }
}

/// Claims one job (a training run first, else an evaluation) and starts it.
async fn claim(
    db: &Db,
    jobs: &Jobs,
    name: &str,
    lease: Duration,
    cannot_run: &mut Vec<i64>,
) -> anyhow::Result<Option<((JobTable, i64), JoinHandle<()>)>> {
    while let Some(id) = db.claim_job(JobTable::Run, name, lease, cannot_run).await? {
        if let Some(handle) = start_run(db, jobs, name, id, cannot_run).await? {
            return Ok(Some(((JobTable::Run, id), handle)));
        }
    }
    while let Some(id) = db.claim_job(JobTable::Evaluation, name, lease, &[]).await? {
        match crate::policy_test::stored_evaluation_job(db, id).await {
            Ok(Some(job)) => {
                tracing::info!("evaluation {id}: claimed");
                if let Some(handle) = jobs.submit_evaluation(job) {
                    return Ok(Some(((JobTable::Evaluation, id), handle)));
                }
            }
            Ok(None) => {
                let why = "its run or the policy checkpoint it tests was deleted";
                db.set_evaluation_status(id, RunStatus::Failed, None, Some(why)).await?;
            }
            Err(e) => {
                let why = format!("this worker cannot run it: {e:#}");
                db.set_evaluation_status(id, RunStatus::Failed, None, Some(&why)).await?;
            }
        }
        db.release_claim(JobTable::Evaluation, name, id).await?;
    }
    Ok(None)
}

/// Starts the claimed run `id` (from its last trainer state when it had begun); `None`
/// when it cannot run, its claim cleared: deleted, or a stored config this build cannot
/// read (a newer build's: this worker never claims it again, and says so; a worker that can
/// read it will run it).
async fn start_run(
    db: &Db,
    jobs: &Jobs,
    name: &str,
    id: i64,
    cannot_run: &mut Vec<i64>,
) -> anyhow::Result<Option<JoinHandle<()>>> {
    let Some(run) = db.get_run(id).await? else {
        db.release_claim(JobTable::Run, name, id).await?;
        return Ok(None);
    };
    let cfg = match landing_learn::TrainConfig::from_stored(run.config.clone()) {
        Ok(cfg) => cfg,
        Err(e) => {
            tracing::warn!(
                "run {id}: this worker cannot run it (its stored config: {e}); left to a \
                 worker that can (a build as new as the one that created it)"
            );
            cannot_run.push(id);
            db.release_claim(JobTable::Run, name, id).await?;
            return Ok(None);
        }
    };
    let resume = if run.status == RunStatus::Running || run.episodes_done > 0 {
        db.latest_checkpoint(id, CheckpointKind::TrainerState).await?.map(|(_, bytes)| bytes)
    } else {
        None
    };
    tracing::info!(
        "run {id}: claimed, {} ({} episodes stored)",
        if resume.is_some() { "resuming from its last checkpoint" } else { "starting" },
        run.episodes_done
    );
    Ok(jobs.submit_training(id, cfg, resume))
}
