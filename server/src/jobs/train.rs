//! Training jobs: the learning library's one training loop (`landing_learn::drive`) on a
//! blocking thread, with a sink that commits each episode before it is published.

use std::collections::{BTreeMap, HashSet};
use std::num::NonZeroUsize;
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::Context;
use landing_db::{
    CheckpointKind, NewRecording, RecordingKind, RunErrorKind, RunStatus, StoredAdvice,
    ValidationFigures,
};
use landing_learn::{
    drive, BestPolicy, DriveEnd, DriveOptions, EpisodeMetrics, RunSink, TrainConfig, Trainer,
    Transition,
};

use super::{Jobs, QueuedAdvice, RunEvent};
use crate::ids::new_recording_id;

/// Which advised episodes a training job takes in before each episode. Live advice is
/// taken in sorted by its id, so that a resumed job, which takes stored advice in again
/// in id order before the episode where it was first taken in, recomputes the same
/// episodes; advice that was never taken in waits until the stored episodes are
/// recomputed, as does advice that arrives meanwhile.
struct AdviceFeed {
    /// Stored advice by the episodes trained when it was taken in.
    again: BTreeMap<u32, Vec<QueuedAdvice>>,
    /// Stored advice never taken in.
    unfed: Vec<QueuedAdvice>,
    /// Episodes already stored: recomputed before anything new is taken in.
    stored_episodes: u32,
    /// Advice ids loaded or taken in by this job, so none is taken in twice.
    seen: HashSet<i64>,
}

impl AdviceFeed {
    fn load(stored: Vec<StoredAdvice>, stored_episodes: u32) -> anyhow::Result<Self> {
        let mut feed = AdviceFeed {
            again: BTreeMap::new(),
            unfed: Vec::new(),
            stored_episodes,
            seen: HashSet::new(),
        };
        for a in stored {
            let transitions = serde_json::from_str(&a.transitions_json)
                .with_context(|| format!("stored advice {} cannot be read", a.id))?;
            feed.seen.insert(a.id);
            let q = QueuedAdvice { id: a.id, transitions };
            match a.fed_before_episode {
                Some(e) => feed.again.entry(e).or_default().push(q),
                None => feed.unfed.push(q),
            }
        }
        Ok(feed)
    }

    /// The advice to take in after `done` episodes; `live` drains the job's queue.
    fn next(&mut self, done: u32, live: impl FnOnce() -> Vec<QueuedAdvice>) -> Vec<QueuedAdvice> {
        let mut feed = self.again.remove(&done).unwrap_or_default();
        if done >= self.stored_episodes {
            feed.append(&mut self.unfed);
            let seen = &mut self.seen;
            let mut fresh: Vec<QueuedAdvice> =
                live().into_iter().filter(|a| seen.insert(a.id)).collect();
            fresh.sort_by_key(|a| a.id);
            feed.append(&mut fresh);
        }
        feed
    }
}

enum Ended {
    Completed,
    Cancelled,
    /// The run was deleted while training.
    Deleted,
    /// A stored trainer state could not be resumed.
    Unresumable(String),
    /// The run had ended (cancelled) before its job began: its end is stored already.
    Settled(RunStatus),
}

/// Why the store sink stopped a run.
enum SinkError {
    /// The run was deleted while training (its rows are gone, so writes fail).
    Deleted,
    Failed(anyhow::Error),
}

/// The job runner's [`RunSink`]: every episode is committed with its recording before it
/// is published on the run's event stream; checkpoints (policy and full trainer state)
/// every `--checkpoint-every` episodes and after the last; each new best policy stored as a
/// checkpoint of source `validation`; web advice in from the store and the live queue.
struct StoreSink<'a> {
    jobs: &'a Jobs,
    rt: &'a tokio::runtime::Handle,
    run_id: i64,
    cancel: &'a AtomicBool,
    advice: AdviceFeed,
    /// The simulator every training recording replays under.
    sim_config_json: String,
}

impl StoreSink<'_> {
    /// Runs one store call to completion on the runtime.
    fn store<T>(
        &self,
        call: impl std::future::Future<Output = Result<T, landing_db::DbError>>,
    ) -> Result<T, SinkError> {
        self.rt.block_on(call).map_err(|e| self.failed(e.into()))
    }

    /// A write that failed: the run was deleted meanwhile, or a real error.
    fn failed(&self, e: anyhow::Error) -> SinkError {
        match self.rt.block_on(self.jobs.db().get_run(self.run_id)) {
            Ok(None) => SinkError::Deleted,
            _ => SinkError::Failed(e),
        }
    }
}

impl RunSink for StoreSink<'_> {
    type Error = SinkError;

    fn stop_requested(&mut self) -> bool {
        self.cancel.load(Ordering::SeqCst)
    }

    fn advice(&mut self, episodes_done: usize) -> Result<Vec<Transition>, SinkError> {
        let done = episodes_done as u32;
        let jobs = self.jobs;
        let (rt, run_id) = (self.rt, self.run_id);
        let mut unreadable = None;
        let feed = self.advice.next(done, || {
            let mut live = jobs.take_advice(run_id);
            if jobs.0.advice_from_store {
                // Accepted by a server on another machine: only the store carries it here.
                match rt.block_on(jobs.db().advice_unfed(run_id)) {
                    Ok(stored) => {
                        for a in stored {
                            match serde_json::from_str(&a.transitions_json) {
                                Ok(transitions) => {
                                    live.push(QueuedAdvice { id: a.id, transitions })
                                }
                                Err(e) => {
                                    unreadable =
                                        Some(anyhow::anyhow!("stored advice {}: {e}", a.id))
                                }
                            }
                        }
                    }
                    // Kept typed: a lost connection is a storage fault (the run is queued
                    // again), not a failure of the run.
                    Err(e) => {
                        unreadable =
                            Some(anyhow::Error::new(e).context(format!("advice of run {run_id}")))
                    }
                }
            }
            live
        });
        if let Some(why) = unreadable {
            return Err(SinkError::Failed(why));
        }
        if feed.is_empty() {
            return Ok(Vec::new());
        }
        let ids: Vec<i64> = feed.iter().map(|a| a.id).collect();
        let transitions: Vec<Transition> = feed.into_iter().flat_map(|a| a.transitions).collect();
        self.store(self.jobs.db().set_advice_fed(&ids, done))?;
        tracing::info!(
            "run {}: taking in {} advised episodes, {} transitions",
            self.run_id,
            ids.len(),
            transitions.len()
        );
        Ok(transitions)
    }

    fn episode(&mut self, m: &EpisodeMetrics) -> Result<(), SinkError> {
        // One serialisation for the row and the event (f32 in shortest form, as the CLI's
        // metrics.jsonl).
        let metrics =
            serde_json::value::to_raw_value(m).map_err(|e| SinkError::Failed(e.into()))?;
        let actions_json =
            serde_json::to_string(&m.actions_mps).map_err(|e| SinkError::Failed(e.into()))?;
        let recording = NewRecording {
            id: new_recording_id(),
            run_id: Some(self.run_id),
            kind: RecordingKind::Training,
            seed: m.seed,
            sim_config_json: self.sim_config_json.clone(),
            policy_checkpoint_id: None,
            actions_json,
            final_state_hash: m.final_state_hash.to_string(),
            outcome: Some(m.outcome.as_str().to_string()),
            episode_idx: Some(m.episode_idx as u32),
            evaluation_id: None,
        };
        let db = self.jobs.db();
        let recording_id = self.store(db.insert_episode(
            self.run_id,
            m.episode_idx as u32,
            m.episode_return as f64,
            m.success,
            metrics.get(),
            Some(&recording),
        ))?;
        self.jobs.publish(self.run_id, RunEvent::Episode { metrics, recording_id });
        Ok(())
    }

    fn best_policy(&mut self, best: &BestPolicy) -> Result<(), SinkError> {
        let figures = ValidationFigures {
            episodes: best.episodes as u32,
            success_rate: best.mean_success_rate,
            landing_distance_m: best.mean_landing_distance_m,
        };
        let db = self.jobs.db();
        let checkpoint_id =
            self.store(db.insert_validation_policy(self.run_id, figures, &best.checkpoint))?;
        let event = RunEvent::BestPolicy {
            checkpoint_id,
            episode_idx: figures.episodes,
            validation_success_rate: figures.success_rate,
        };
        self.jobs.publish(self.run_id, event);
        Ok(())
    }

    fn checkpoint(&mut self, trainer: &Trainer) -> Result<(), SinkError> {
        let episode_idx = trainer.episodes_done() as u32;
        let (policy, state) = (trainer.policy_checkpoint(), trainer.save_state());
        let db = self.jobs.db();
        let checkpoint_id = self.store(db.insert_checkpoint(
            self.run_id,
            episode_idx,
            CheckpointKind::Policy,
            &policy,
        ))?;
        self.store(db.insert_checkpoint(
            self.run_id,
            episode_idx,
            CheckpointKind::TrainerState,
            &state,
        ))?;
        self.jobs.publish(self.run_id, RunEvent::Checkpoint { checkpoint_id, episode_idx });
        Ok(())
    }
}

impl Jobs {
    /// Queues a training run; `resume` is a trainer state to continue from. The job's task,
    /// or `None` when this process runs no jobs (the run waits in the store for a worker).
    pub fn submit_training(
        &self,
        run_id: i64,
        cfg: TrainConfig,
        resume: Option<Vec<u8>>,
    ) -> Option<tokio::task::JoinHandle<()>> {
        if !self.runs_here() {
            return None;
        }
        let cancel = self.register(run_id);
        // A mark left by an earlier job of the run (abandoned after it had ended) is not this one's.
        self.take_abandoned(run_id);
        let jobs = self.clone();
        Some(tokio::spawn(async move {
            let _slot = jobs.0.slots.acquire(super::slots::JobKind::Training).await;
            let result = if cancel.load(Ordering::SeqCst) {
                Ok(Ok(Ended::Cancelled))
            } else {
                let handle = tokio::runtime::Handle::current();
                let j = jobs.clone();
                let flag = cancel.clone();
                tokio::task::spawn_blocking(move || {
                    j.train_blocking(&handle, run_id, cfg, resume, &flag)
                })
                .await
            };
            match result {
                _ if jobs.take_abandoned(run_id) => {
                    tracing::warn!("run {run_id}: stopped without storing an end (given back, or its claim lost)");
                }
                Ok(Ok(Ended::Completed)) => {
                    jobs.set_status(run_id, RunStatus::Completed, None).await
                }
                Ok(Ok(Ended::Cancelled)) => {
                    jobs.set_status(run_id, RunStatus::Cancelled, None).await
                }
                Ok(Ok(Ended::Deleted)) => {}
                Ok(Ok(Ended::Settled(status))) => {
                    tracing::info!(
                        "run {run_id}: {} before its job began; not started",
                        status.as_str()
                    );
                }
                Ok(Ok(Ended::Unresumable(why))) => {
                    jobs.set_status(run_id, RunStatus::Interrupted, Some(why)).await
                }
                Ok(Err(e)) => {
                    tracing::error!("run {run_id} failed: {e:#}");
                    let kind = super::is_storage_fault(&e).then_some(RunErrorKind::Storage);
                    jobs.set_failed(run_id, format!("{e:#}"), kind).await
                }
                Err(join) => {
                    tracing::error!("run {run_id}: training thread panicked: {join}");
                    jobs.set_status(
                        run_id,
                        RunStatus::Failed,
                        Some("training stopped unexpectedly (see the server log)".into()),
                    )
                    .await
                }
            }
            jobs.unregister(run_id, &cancel);
            jobs.announce_ended(run_id);
        }))
    }

    /// Opens (or resumes) the run's trainer and drives it with a [`StoreSink`].
    fn train_blocking(
        &self,
        rt: &tokio::runtime::Handle,
        run_id: i64,
        cfg: TrainConfig,
        resume: Option<Vec<u8>>,
        cancel: &AtomicBool,
    ) -> anyhow::Result<Ended> {
        let advisor = landing_learn::default_advisor(&cfg);
        let mut trainer = match resume {
            Some(bytes) => match Trainer::resume(cfg, advisor, &bytes) {
                Ok(t) => t,
                Err(e) => {
                    let why = format!("cannot resume from the last checkpoint: {e}");
                    return Ok(Ended::Unresumable(why));
                }
            },
            None => Trainer::new(cfg, advisor).context("cannot start training")?,
        };
        let sim_config_json = serde_json::to_string(&trainer.config().sim_config())?;
        let db = self.db();
        let loaded = rt.block_on(async {
            let Some(run) = db.get_run(run_id).await? else { return anyhow::Ok(None) };
            let advice = db.advice_to_feed(run_id, trainer.episodes_done() as u32).await?;
            // The best policy already stored: only a later one is stored again (a resumed run
            // recomputes the bests after its state deterministically).
            let best = db.validation_policy(run_id).await?.map(|c| c.episode_idx as usize);
            if !db.set_run_running(run_id).await? {
                // Ended meanwhile, or deleted (`None`).
                return Ok(db.get_run(run_id).await?.map(|r| Err(r.status)));
            }
            Ok(Some(Ok((run.episodes_done, advice, best))))
        })?;
        let (episodes_stored, stored_advice, best) = match loaded {
            None => return Ok(Ended::Deleted),
            Some(Err(status)) => return Ok(Ended::Settled(status)),
            Some(Ok(loaded)) => loaded,
        };
        self.publish(run_id, RunEvent::Status { status: RunStatus::Running, error: None });
        let mut sink = StoreSink {
            jobs: self,
            rt,
            run_id,
            cancel,
            advice: AdviceFeed::load(stored_advice, episodes_stored)?,
            sim_config_json,
        };
        let options = DriveOptions {
            checkpoint_every: NonZeroUsize::new(self.0.checkpoint_every as usize),
            best_stored_after: best,
        };
        match drive(&mut trainer, &mut sink, options) {
            Ok(DriveEnd::Finished) => Ok(Ended::Completed),
            Ok(DriveEnd::Stopped) => Ok(Ended::Cancelled),
            Err(SinkError::Deleted) => Ok(Ended::Deleted),
            Err(SinkError::Failed(e)) => Err(e),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn stored(id: i64, fed: Option<u32>) -> StoredAdvice {
        StoredAdvice { id, fed_before_episode: fed, transitions_json: "[]".into() }
    }
    fn queued(id: i64) -> QueuedAdvice {
        QueuedAdvice { id, transitions: vec![] }
    }
    fn ids(v: Vec<QueuedAdvice>) -> Vec<i64> {
        v.into_iter().map(|a| a.id).collect()
    }

    #[test]
    fn stored_advice_comes_back_where_it_was_fed_and_new_advice_waits_for_the_recomputed_episodes()
    {
        // Resumed after 2 episodes with 5 stored: advice 3 was fed after 2 episodes, 4 after 4, 7 never.
        let mut feed =
            AdviceFeed::load(vec![stored(3, Some(2)), stored(4, Some(4)), stored(7, None)], 5)
                .unwrap();
        let live_never =
            || -> Vec<QueuedAdvice> { panic!("the live queue is not drained while recomputing") };
        assert_eq!(ids(feed.next(2, live_never)), vec![3]);
        assert_eq!(ids(feed.next(3, live_never)), Vec::<i64>::new());
        assert_eq!(ids(feed.next(4, live_never)), vec![4]);
        // Recomputed: the never-fed one, then live advice by id, without what was loaded already.
        assert_eq!(ids(feed.next(5, || vec![queued(9), queued(7), queued(8)])), vec![7, 8, 9]);
        assert_eq!(ids(feed.next(6, || vec![queued(9), queued(10)])), vec![10]);
    }

    #[test]
    fn unreadable_stored_advice_is_an_error() {
        let bad = StoredAdvice { id: 1, fed_before_episode: None, transitions_json: "{".into() };
        let e = AdviceFeed::load(vec![bad], 0).err().expect("an error");
        assert!(format!("{e:#}").contains("stored advice 1"), "{e:#}");
    }
}
