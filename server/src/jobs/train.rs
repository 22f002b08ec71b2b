//! Training jobs: the learning library's loop on a blocking thread, each
//! episode committed before it is published.

use std::collections::{BTreeMap, HashSet};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use anyhow::Context;
use landing_db::{
    CheckpointKind, NewRecording, RecordingKind, RunStatus, StoredAdvice, ValidationFigures,
};
use landing_learn::{TrainConfig, Trainer};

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
}

impl Jobs {
    /// Queues a training run; `resume` is a trainer state to continue from.
    pub fn submit_training(&self, run_id: i64, cfg: TrainConfig, resume: Option<Vec<u8>>) {
        let cancel = self.register(run_id);
        let jobs = self.clone();
        tokio::spawn(async move {
            let _permit = match jobs.0.permits.clone().acquire_owned().await {
                Ok(p) => p,
                Err(_) => return, // runner shut down
            };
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
                Ok(Ok(Ended::Completed)) => {
                    jobs.set_status(run_id, RunStatus::Completed, None).await
                }
                Ok(Ok(Ended::Cancelled)) => {
                    jobs.set_status(run_id, RunStatus::Cancelled, None).await
                }
                Ok(Ok(Ended::Deleted)) => {}
                Ok(Ok(Ended::Unresumable(why))) => {
                    jobs.set_status(run_id, RunStatus::Interrupted, Some(why)).await
                }
                Ok(Err(e)) => {
                    tracing::error!("run {run_id} failed: {e:#}");
                    jobs.set_status(run_id, RunStatus::Failed, Some(format!("{e:#}"))).await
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
            jobs.unregister(run_id);
        });
    }

    fn train_blocking(
        &self,
        rt: &tokio::runtime::Handle,
        run_id: i64,
        cfg: TrainConfig,
        resume: Option<Vec<u8>>,
        cancel: &Arc<AtomicBool>,
    ) -> anyhow::Result<Ended> {
        let db = self.db();
        let advisor = landing_learn::default_advisor(&cfg);
        let mut trainer = match resume {
            Some(bytes) => match Trainer::resume(cfg, advisor, &bytes) {
                Ok(t) => t,
                Err(e) => {
                    return Ok(Ended::Unresumable(format!(
                        "cannot resume from the last checkpoint: {e}"
                    )))
                }
            },
            None => Trainer::new(cfg, advisor).context("cannot start training")?,
        };
        let Some(run) = rt.block_on(db.get_run(run_id))? else {
            return Ok(Ended::Deleted);
        };
        let mut advice = AdviceFeed::load(
            rt.block_on(db.advice_to_feed(run_id, trainer.episodes_done() as u32))?,
            run.episodes_done,
        )?;
        rt.block_on(db.set_run_status(run_id, RunStatus::Running, None))?;
        self.publish(run_id, RunEvent::Status { status: RunStatus::Running, error: None });
        let every = self.0.checkpoint_every as usize;
        let sim_config_json = serde_json::to_string(&trainer.config().sim_config())?;
        // Episodes of the best policy already stored. A later best has more episodes;
        // a resumed run recomputes the bests after its state deterministically.
        let mut stored_best =
            rt.block_on(db.validation_policy(run_id))?.map(|c| c.episode_idx as usize);
        while !trainer.is_finished() {
            if cancel.load(Ordering::SeqCst) {
                return Ok(Ended::Cancelled);
            }
            let done = trainer.episodes_done() as u32;
            let feed = advice.next(done, || self.take_advice(run_id));
            if !feed.is_empty() {
                let ids: Vec<i64> = feed.iter().map(|a| a.id).collect();
                let transitions: Vec<landing_learn::Transition> =
                    feed.into_iter().flat_map(|a| a.transitions).collect();
                let coached = trainer.ingest_advised_transitions(&transitions);
                rt.block_on(db.set_advice_fed(&ids, done))?;
                tracing::info!("run {run_id}: ingested {} advised episodes, {} transitions ({coached} coached)", ids.len(), transitions.len());
            }
            let m = trainer.run_episode();
            // Stored as the CLI writes metrics.jsonl (f32 in shortest form).
            let text = serde_json::to_string(&m)?;
            let metrics: serde_json::Value = serde_json::from_str(&text)?;
            let recording = NewRecording {
                id: new_recording_id(),
                run_id: Some(run_id),
                kind: RecordingKind::Training,
                seed: m.seed,
                sim_config_json: sim_config_json.clone(),
                policy_checkpoint_id: None,
                actions_json: serde_json::to_string(&m.actions_mps)?,
                final_state_hash: m.final_state_hash.clone(),
                outcome: Some(m.outcome.as_str().to_string()),
                episode_idx: Some(m.episode_idx as u32),
                evaluation_id: None,
            };
            let stored = rt.block_on(db.insert_episode(
                run_id,
                m.episode_idx as u32,
                m.episode_return as f64,
                m.success,
                &text,
                Some(&recording),
            ));
            let recording_id = match stored {
                Ok(id) => id,
                Err(e) => {
                    if rt.block_on(db.get_run(run_id))?.is_none() {
                        return Ok(Ended::Deleted);
                    }
                    return Err(e.into());
                }
            };
            self.publish(run_id, RunEvent::Episode { metrics, recording_id });
            if let Some(best) =
                trainer.best_policy().filter(|b| stored_best.is_none_or(|s| b.episodes > s))
            {
                let figures = ValidationFigures {
                    episodes: best.episodes as u32,
                    success_rate: best.mean_success_rate,
                    landing_distance_m: best.mean_landing_distance_m,
                };
                let checkpoint_id = match rt.block_on(db.insert_validation_policy(
                    run_id,
                    figures,
                    &best.checkpoint,
                )) {
                    Ok(id) => id,
                    Err(_) if rt.block_on(db.get_run(run_id))?.is_none() => {
                        return Ok(Ended::Deleted)
                    }
                    Err(e) => return Err(e.into()),
                };
                stored_best = Some(best.episodes);
                self.publish(
                    run_id,
                    RunEvent::BestPolicy {
                        checkpoint_id,
                        episode_idx: figures.episodes,
                        validation_success_rate: figures.success_rate,
                    },
                );
            }
            let done = trainer.episodes_done();
            if done % every == 0 || trainer.is_finished() {
                let episode_idx = done as u32;
                let policy = trainer.policy_checkpoint();
                let state = trainer.save_state();
                let checkpoint_id = rt.block_on(db.insert_checkpoint(
                    run_id,
                    episode_idx,
                    CheckpointKind::Policy,
                    &policy,
                ))?;
                rt.block_on(db.insert_checkpoint(
                    run_id,
                    episode_idx,
                    CheckpointKind::TrainerState,
                    &state,
                ))?;
                self.publish(run_id, RunEvent::Checkpoint { checkpoint_id, episode_idx });
            }
        }
        Ok(Ended::Completed)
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
