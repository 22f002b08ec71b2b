//! The job runner: training runs and evaluations as background jobs with
//! bounded concurrency (a waiting evaluation first: `slots`), cancellation, progress published to listeners, and
//! recovery after a restart.
//!
//! States: queued -> running -> completed | failed | cancelled (| interrupted
//! when a restart cannot resume). A run that failed for a storage fault (disk
//! full, I/O error: `error_kind` `storage`) goes back to queued when resumed
//! (`POST /api/runs/{id}/resume`, or at start-up) and continues from its last
//! trainer state, like a restart. An episode is *acknowledged* once its row is
//! committed; only then is it published. Trainer states are checkpointed every
//! `checkpoint_every` episodes; a restart resumes from the last one and
//! recomputes the episodes after it, which training's determinism makes
//! identical to the stored ones: web advice is stored with the number of
//! episodes after which the trainer took it in, and a resumed trainer takes it
//! in again at the same point (advice it never took in comes after the
//! recomputed episodes).

mod evaluate;
mod slots;
mod train;

use std::collections::{HashMap, HashSet};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use landing_db::{Db, DbError, DbResult, RecordingId, RunErrorKind, RunStatus};
use serde::Serialize;
use tokio::sync::broadcast;

pub use evaluate::EvaluationJob;

/// Something that happened to a run, as sent to live listeners.
#[derive(Clone, Debug, Serialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum RunEvent {
    /// A committed episode and its replay link id.
    Episode {
        metrics: Box<serde_json::value::RawValue>,
        recording_id: Option<RecordingId>,
    },
    Status {
        status: RunStatus,
        error: Option<String>,
    },
    Checkpoint {
        checkpoint_id: i64,
        episode_idx: u32,
    },
    /// Validation kept a new best policy (stored as a checkpoint of source "validation").
    BestPolicy {
        checkpoint_id: i64,
        episode_idx: u32,
        validation_success_rate: f64,
    },
}

impl RunEvent {
    pub fn name(&self) -> &'static str {
        match self {
            RunEvent::Episode { .. } => "episode",
            RunEvent::Status { .. } => "status",
            RunEvent::Checkpoint { .. } => "checkpoint",
            RunEvent::BestPolicy { .. } => "best_policy",
        }
    }
}

#[derive(Clone)]
pub struct Jobs(Arc<Inner>);

/// How often, and how long apart, a status write that met a storage fault is tried again.
const STATUS_STORE_TRIES: u32 = 300;
const STATUS_STORE_INTERVAL: Duration = Duration::from_secs(2);

/// Whether a job's error comes from the storage (disk full, I/O): such a run is resumable.
pub fn is_storage_fault(e: &anyhow::Error) -> bool {
    e.chain().any(|c| c.downcast_ref::<DbError>().is_some_and(DbError::is_storage_fault))
}

/// An accepted advised episode waiting for the trainer.
struct QueuedAdvice {
    /// Its row in the `advice` table.
    id: i64,
    transitions: Vec<landing_learn::Transition>,
}

struct Inner {
    db: Db,
    slots: Arc<slots::Slots>,
    /// Cancel flags of queued and running training jobs.
    active: Mutex<HashMap<i64, Arc<AtomicBool>>>,
    channels: Mutex<HashMap<i64, broadcast::Sender<RunEvent>>>,
    /// Advised episodes from web users (advice id, transitions), fed to the run before its next episode.
    advice: Mutex<HashMap<i64, Vec<QueuedAdvice>>>,
    /// The run id of every training or evaluation job that ended (see [`Jobs::subscribe_ended`]).
    ended: broadcast::Sender<i64>,
    checkpoint_every: u32,
    /// Whether this process runs jobs (`--max-jobs` above 0); a server with none leaves
    /// every job queued in the store for workers.
    runs_here: bool,
    /// A worker's runner: advice accepted by a server elsewhere is read from the store.
    advice_from_store: bool,
    /// Runs stopped because this process no longer holds their claim: their end is not stored.
    abandoned: Mutex<HashSet<i64>>,
}

impl Jobs {
    /// The server's runner: `max_concurrent` jobs at once (0: none, workers run them).
    pub fn new(db: Db, max_concurrent: usize, checkpoint_every: u32) -> Self {
        Jobs::build(db, max_concurrent, checkpoint_every, false)
    }

    /// A worker's runner (`landing-lab worker`): the same jobs, with advice read from the store.
    pub fn for_worker(db: Db, max_concurrent: usize, checkpoint_every: u32) -> Self {
        Jobs::build(db, max_concurrent.max(1), checkpoint_every, true)
    }

    fn build(db: Db, max_concurrent: usize, checkpoint_every: u32, worker: bool) -> Self {
        Jobs(Arc::new(Inner {
            db,
            slots: slots::Slots::new(max_concurrent.max(1)),
            active: Mutex::new(HashMap::new()),
            channels: Mutex::new(HashMap::new()),
            advice: Mutex::new(HashMap::new()),
            ended: broadcast::channel(256).0,
            checkpoint_every: checkpoint_every.max(1),
            runs_here: max_concurrent > 0,
            advice_from_store: worker,
            abandoned: Mutex::new(HashSet::new()),
        }))
    }

    /// Whether this process runs jobs; without, submitted jobs stay queued for workers.
    pub fn runs_here(&self) -> bool {
        self.0.runs_here
    }

    /// Stops a run's job without storing its end: another worker holds its claim now.
    pub fn abandon(&self, run_id: i64) {
        self.0.abandoned.lock().unwrap_or_else(|p| p.into_inner()).insert(run_id);
        self.cancel(run_id);
    }

    /// Whether the run's job was abandoned (and forgets it).
    fn take_abandoned(&self, run_id: i64) -> bool {
        self.0.abandoned.lock().unwrap_or_else(|p| p.into_inner()).remove(&run_id)
    }

    fn db(&self) -> &Db {
        &self.0.db
    }

    /// Live events of a run from now on.
    pub fn subscribe(&self, run_id: i64) -> broadcast::Receiver<RunEvent> {
        let mut channels = self.0.channels.lock().unwrap_or_else(|p| p.into_inner());
        channels.entry(run_id).or_insert_with(|| broadcast::channel(1024).0).subscribe()
    }

    /// The run ids of training and evaluation jobs as they end (their outcome stored):
    /// what moves a study on. A receiver that lags behind must look at everything again.
    pub fn subscribe_ended(&self) -> broadcast::Receiver<i64> {
        self.0.ended.subscribe()
    }

    fn announce_ended(&self, run_id: i64) {
        let _ = self.0.ended.send(run_id); // no study listening is fine
    }

    fn publish(&self, run_id: i64, event: RunEvent) {
        let channels = self.0.channels.lock().unwrap_or_else(|p| p.into_inner());
        if let Some(tx) = channels.get(&run_id) {
            let _ = tx.send(event); // no listener is fine
        }
    }

    /// Asks a queued or running job to stop; true if there was one.
    pub fn cancel(&self, run_id: i64) -> bool {
        let active = self.0.active.lock().unwrap_or_else(|p| p.into_inner());
        match active.get(&run_id) {
            Some(flag) => {
                flag.store(true, Ordering::SeqCst);
                true
            }
            None => false,
        }
    }

    /// Queues an advised episode (stored as advice `advice_id`) for a run's next episode.
    pub fn push_advice(
        &self,
        run_id: i64,
        advice_id: i64,
        transitions: Vec<landing_learn::Transition>,
    ) {
        let mut advice = self.0.advice.lock().unwrap_or_else(|p| p.into_inner());
        advice.entry(run_id).or_default().push(QueuedAdvice { id: advice_id, transitions });
    }

    fn take_advice(&self, run_id: i64) -> Vec<QueuedAdvice> {
        self.0.advice.lock().unwrap_or_else(|p| p.into_inner()).remove(&run_id).unwrap_or_default()
    }

    fn register(&self, run_id: i64) -> Arc<AtomicBool> {
        let flag = Arc::new(AtomicBool::new(false));
        self.0.active.lock().unwrap_or_else(|p| p.into_inner()).insert(run_id, flag.clone());
        flag
    }

    /// Forgets a job's cancel flag, unless a newer job of the run (resumed meanwhile) holds the entry.
    fn unregister(&self, run_id: i64, flag: &Arc<AtomicBool>) {
        let mut active = self.0.active.lock().unwrap_or_else(|p| p.into_inner());
        if active.get(&run_id).is_some_and(|f| Arc::ptr_eq(f, flag)) {
            active.remove(&run_id);
        }
    }

    /// Cancels a queued or running run (`status`, as stored): its job is told to stop, and
    /// a queued run (whose job only wakes when a slot frees) or one left without a job
    /// (cannot normally happen) is settled as cancelled at once.
    pub async fn cancel_run(&self, run_id: i64, status: RunStatus) -> DbResult<()> {
        let had_job = self.cancel(run_id);
        if status == RunStatus::Queued || !had_job {
            self.settle_cancelled(run_id).await?;
        }
        Ok(())
    }

    /// Stores as cancelled a run with no job training it (queued, or left without one) and
    /// tells its live listeners, whose streams end with it.
    async fn settle_cancelled(&self, run_id: i64) -> DbResult<()> {
        self.db().set_run_status(run_id, RunStatus::Cancelled, None).await?;
        self.publish(run_id, RunEvent::Status { status: RunStatus::Cancelled, error: None });
        self.announce_ended(run_id);
        Ok(())
    }

    async fn set_status(&self, run_id: i64, status: RunStatus, error: Option<String>) {
        self.store_status(run_id, status, error, None).await
    }

    /// Stores a job's end (the run resumable if `kind` is a storage fault) and publishes it.
    async fn set_failed(&self, run_id: i64, error: String, kind: Option<RunErrorKind>) {
        self.store_status(run_id, RunStatus::Failed, Some(error), kind).await
    }

    /// A storage fault may keep the status itself from being stored: it is tried again
    /// for a while, since a run left `running` with no job would wait for a restart.
    async fn store_status(
        &self,
        run_id: i64,
        status: RunStatus,
        error: Option<String>,
        kind: Option<RunErrorKind>,
    ) {
        let mut tries = 0;
        loop {
            let stored = match (status, kind) {
                (RunStatus::Failed, Some(kind)) => {
                    self.db()
                        .set_run_failed(run_id, error.as_deref().unwrap_or(""), Some(kind))
                        .await
                }
                _ => self.db().set_run_status(run_id, status, error.as_deref()).await,
            };
            match stored {
                Ok(()) => break,
                Err(e) if e.is_storage_fault() && tries < STATUS_STORE_TRIES => {
                    tries += 1;
                    tracing::warn!(
                        "run {run_id}: cannot store status {} yet: {e}",
                        status.as_str()
                    );
                    tokio::time::sleep(STATUS_STORE_INTERVAL).await;
                }
                Err(e) => {
                    tracing::error!("run {run_id}: cannot store status {}: {e}", status.as_str());
                    break;
                }
            }
        }
        self.publish(run_id, RunEvent::Status { status, error });
    }

    /// Resumes a run that failed for a storage fault from its last trainer state (from
    /// the start without one); false if it is not, or no longer, such a run.
    pub async fn resume_after_storage_fault(
        &self,
        run_id: i64,
        cfg: landing_learn::TrainConfig,
    ) -> DbResult<bool> {
        let state = self
            .db()
            .latest_checkpoint(run_id, landing_db::CheckpointKind::TrainerState)
            .await?
            .map(|(_, bytes)| bytes);
        if !self.db().requeue_after_storage_fault(run_id).await? {
            return Ok(false);
        }
        tracing::info!(
            "run {run_id}: resuming after a storage fault, {}",
            if state.is_some() { "from its last checkpoint" } else { "from the start" }
        );
        self.publish(run_id, RunEvent::Status { status: RunStatus::Queued, error: None });
        self.submit_training(run_id, cfg, state);
        Ok(true)
    }

    /// At start-up: resume runs that were running, start queued ones, and mark
    /// unfinished evaluations interrupted.
    pub async fn recover(&self) -> anyhow::Result<()> {
        if !self.runs_here() {
            // Workers take over what was left: claims whose leases expire.
            return Ok(());
        }
        let n = self.db().interrupt_unfinished_evaluations().await?;
        if n > 0 {
            tracing::warn!("{n} evaluation(s) were interrupted by the last stop");
        }
        for status in [RunStatus::Running, RunStatus::Queued] {
            for run in self.db().runs_with_status(status).await? {
                let cfg = match landing_learn::TrainConfig::from_stored(run.config.clone()) {
                    Ok(cfg) => cfg,
                    Err(e) => {
                        self.set_status(
                            run.id,
                            RunStatus::Interrupted,
                            Some(format!("stored config cannot be read: {e}")),
                        )
                        .await;
                        continue;
                    }
                };
                let resume = if status == RunStatus::Running {
                    self.db()
                        .latest_checkpoint(run.id, landing_db::CheckpointKind::TrainerState)
                        .await?
                        .map(|(_, bytes)| bytes)
                } else {
                    None
                };
                tracing::info!(
                    "run {}: {} after restart ({} episodes stored)",
                    run.id,
                    if resume.is_some() { "resuming from its last checkpoint" } else { "starting" },
                    run.episodes_done
                );
                self.submit_training(run.id, cfg, resume);
            }
        }
        // Runs that failed for a storage fault; if the storage is still failing, they wait
        // for `POST /api/runs/{id}/resume` (or the next start).
        for run in self.db().runs_with_status(RunStatus::Failed).await? {
            if run.error_kind != Some(RunErrorKind::Storage) {
                continue;
            }
            let resumed = match landing_learn::TrainConfig::from_stored(run.config.clone()) {
                Ok(cfg) => self.resume_after_storage_fault(run.id, cfg).await,
                Err(e) => {
                    tracing::error!("run {}: stored config cannot be read: {e}", run.id);
                    continue;
                }
            };
            if let Err(e) = resumed {
                tracing::warn!("run {}: cannot resume after its storage fault yet: {e}", run.id);
            }
        }
        Ok(())
    }
}
