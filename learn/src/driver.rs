//! The one training loop that every front end runs (the CLI's `train`, the server's job
//! runner): advice in, an episode, its products out, checkpoints and new best policies at
//! their moments. Where things go, and what comes in from outside, is a [`RunSink`]'s
//! business: files for the CLI, the run store for the server.

use std::num::NonZeroUsize;

use crate::replay::Transition;
use crate::trainer::{BestPolicy, EpisodeMetrics, Trainer};

/// Where a training run's products go, and what comes in from outside. Each method is
/// called from the driver's thread, in episode order; an error stops the run and is
/// returned by [`drive`].
pub trait RunSink {
    type Error;

    /// Asked before every episode: true stops the run there (a cancelled job).
    fn stop_requested(&mut self) -> bool {
        false
    }

    /// Advised transitions for the trainer to take in before the episode that follows
    /// `episodes_done` episodes (web advice, in a deterministic order).
    fn advice(&mut self, episodes_done: usize) -> Result<Vec<Transition>, Self::Error> {
        let _ = episodes_done;
        Ok(Vec::new())
    }

    /// A finished episode.
    fn episode(&mut self, metrics: &EpisodeMetrics) -> Result<(), Self::Error>;

    /// Validation kept a better policy than any passed here before (or than the one the
    /// run had already stored, [`DriveOptions::best_stored_after`]).
    fn best_policy(&mut self, best: &BestPolicy) -> Result<(), Self::Error>;

    /// A checkpoint moment: every [`DriveOptions::checkpoint_every`] episodes, and after
    /// the last one. `trainer` gives the policy and the full state to keep.
    fn checkpoint(&mut self, trainer: &Trainer) -> Result<(), Self::Error>;
}

/// How [`drive`] paces a run.
#[derive(Clone, Copy, Debug, Default)]
pub struct DriveOptions {
    /// Checkpoints every this many episodes (counted from the run's start); `None`: after
    /// the last episode only.
    pub checkpoint_every: Option<NonZeroUsize>,
    /// The episodes after which the best policy the sink already holds was kept (a
    /// resumed run): only a later best is passed to [`RunSink::best_policy`].
    pub best_stored_after: Option<usize>,
}

/// How a driven run ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DriveEnd {
    /// Every episode of the config ran.
    Finished,
    /// [`RunSink::stop_requested`] said so before an episode.
    Stopped,
}

/// Runs `trainer` to the end of its config (or until the sink asks it to stop), handing
/// everything it makes to `sink`.
pub fn drive<S: RunSink>(
    trainer: &mut Trainer,
    sink: &mut S,
    options: DriveOptions,
) -> Result<DriveEnd, S::Error> {
    let mut best_stored_after = options.best_stored_after;
    while !trainer.is_finished() {
        if sink.stop_requested() {
            return Ok(DriveEnd::Stopped);
        }
        let advice = sink.advice(trainer.episodes_done())?;
        if !advice.is_empty() {
            trainer.ingest_advised_transitions(&advice);
        }
        let metrics = trainer.run_episode();
        sink.episode(&metrics)?;
        if let Some(best) =
            trainer.best_policy().filter(|b| best_stored_after.is_none_or(|s| b.episodes > s))
        {
            sink.best_policy(best)?;
            best_stored_after = Some(best.episodes);
        }
        let done = trainer.episodes_done();
        if trainer.is_finished() || options.checkpoint_every.is_some_and(|n| done % n == 0) {
            sink.checkpoint(trainer)?;
        }
    }
    Ok(DriveEnd::Finished)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{Algo, TrainConfig};
    use crate::tests::tiny;
    use crate::NoAdvisor;

    /// Writes down what the driver hands it.
    #[derive(Default)]
    struct Log {
        events: Vec<String>,
        stop_before: Option<usize>,
        episodes: usize,
    }

    impl RunSink for Log {
        type Error = String;
        fn stop_requested(&mut self) -> bool {
            self.stop_before == Some(self.episodes)
        }
        fn advice(&mut self, episodes_done: usize) -> Result<Vec<Transition>, String> {
            self.events.push(format!("advice {episodes_done}"));
            Ok(Vec::new())
        }
        fn episode(&mut self, m: &EpisodeMetrics) -> Result<(), String> {
            self.episodes += 1;
            self.events.push(format!("episode {}", m.episode_idx));
            Ok(())
        }
        fn best_policy(&mut self, best: &BestPolicy) -> Result<(), String> {
            self.events.push(format!("best {}", best.episodes));
            Ok(())
        }
        fn checkpoint(&mut self, t: &Trainer) -> Result<(), String> {
            self.events.push(format!("checkpoint {}", t.episodes_done()));
            Ok(())
        }
    }

    fn trainer(episodes: usize, validate_every: usize) -> Trainer {
        let mut cfg: TrainConfig = tiny(Algo::Td3);
        cfg.episodes = episodes;
        cfg.validation.every_episodes = validate_every;
        cfg.validation.trials_per_speed = 1;
        cfg.validation.speeds_mps = vec![0.2];
        Trainer::new(cfg, Box::new(NoAdvisor)).unwrap()
    }

    #[test]
    fn every_episode_checkpoint_and_best_reaches_the_sink_in_order() {
        let mut log = Log::default();
        let every = NonZeroUsize::new(2);
        let options = DriveOptions { checkpoint_every: every, best_stored_after: None };
        let end = drive(&mut trainer(3, 2), &mut log, options).unwrap();
        assert_eq!(end, DriveEnd::Finished);
        let want = ["advice 0", "episode 0", "advice 1", "episode 1", "best 2", "checkpoint 2"];
        assert_eq!(log.events[..6], want);
        assert_eq!(log.events[6..], ["advice 2", "episode 2", "checkpoint 3"]);
    }

    #[test]
    fn a_stored_best_is_not_passed_again_and_a_stop_ends_the_run_before_an_episode() {
        let mut log = Log { stop_before: Some(3), ..Log::default() };
        let options = DriveOptions { checkpoint_every: None, best_stored_after: Some(2) };
        let end = drive(&mut trainer(4, 2), &mut log, options).unwrap();
        assert_eq!(end, DriveEnd::Stopped);
        assert_eq!(
            log.events,
            ["advice 0", "episode 0", "advice 1", "episode 1", "advice 2", "episode 2"]
        );
    }

    #[test]
    fn a_sink_error_stops_the_run_and_is_returned() {
        struct Failing;
        impl RunSink for Failing {
            type Error = &'static str;
            fn episode(&mut self, _: &EpisodeMetrics) -> Result<(), &'static str> {
                Err("disk full")
            }
            fn best_policy(&mut self, _: &BestPolicy) -> Result<(), &'static str> {
                Ok(())
            }
            fn checkpoint(&mut self, _: &Trainer) -> Result<(), &'static str> {
                Ok(())
            }
        }
        let mut t = trainer(3, 0);
        assert_eq!(drive(&mut t, &mut Failing, DriveOptions::default()), Err("disk full"));
        assert_eq!(t.episodes_done(), 1);
    }
}
