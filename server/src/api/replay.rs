//! Replays of client action logs for the recordings and advice endpoints: their cost
//! is bounded before they start, and they stop when the request ends (its future is
//! dropped: the client went away, or the request timed out).

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use landing_sim::replay::{check_replay_cost, replay_verified_until, Replay, ReplayError};
use landing_sim::{SimConfig, StateHash};

use super::error::{invalid, ApiError, ApiResult};

/// Checks the replay's cost, then replays on a blocking thread and verifies the final
/// hash; the thread stops between control steps once the caller's future is dropped.
pub async fn replay_bounded(
    config: SimConfig,
    seed: u64,
    actions: Vec<[f32; 3]>,
    hash: StateHash,
) -> ApiResult<Replay> {
    check_replay_cost(&config, actions.len()).map_err(replay_error)?;
    run_until_dropped(move |stop| replay_verified_until(&config, seed, &actions, hash, stop))
        .await?
        .map_err(replay_error)
}

fn replay_error(e: ReplayError) -> ApiError {
    match e {
        ReplayError::Config(c) => invalid(format!("config.{}", c.field), c.message),
        e @ ReplayError::TooCostly { .. } => invalid("actions", e.to_string()),
        // A mismatch's message does not hold the replayed hash (landing_sim makes sure).
        e => invalid("final_state_hash", format!("the episode does not replay: {e}")),
    }
}

/// Sets its flag when dropped.
struct StopOnDrop(Arc<AtomicBool>);

impl Drop for StopOnDrop {
    fn drop(&mut self) {
        self.0.store(true, Ordering::Relaxed);
    }
}

/// Runs `work` on a blocking thread with a flag that is set when the returned future
/// is dropped before it finishes; `work` should check it and stop.
pub async fn run_until_dropped<T: Send + 'static>(
    work: impl FnOnce(&AtomicBool) -> T + Send + 'static,
) -> ApiResult<T> {
    let stop = Arc::new(AtomicBool::new(false));
    let _stop_on_drop = StopOnDrop(stop.clone());
    tokio::task::spawn_blocking(move || work(&stop)).await.map_err(|e| ApiError::Internal(e.into()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    #[tokio::test]
    async fn dropping_the_future_stops_the_work() {
        let (done_tx, done_rx) = std::sync::mpsc::channel();
        let work = run_until_dropped(move |stop| {
            let start = std::time::Instant::now();
            while !stop.load(Ordering::Relaxed) && start.elapsed() < Duration::from_secs(20) {
                std::thread::sleep(Duration::from_millis(1));
            }
            let _ = done_tx.send(start.elapsed());
        });
        assert!(tokio::time::timeout(Duration::from_millis(50), work).await.is_err());
        let ran = done_rx.recv_timeout(Duration::from_secs(5)).expect("the work stopped");
        assert!(ran < Duration::from_secs(5), "ran {ran:?}");
    }

    #[tokio::test]
    async fn a_costly_replay_is_refused_before_it_starts() {
        let config = SimConfig { physics_hz: 5000.0, control_hz: 1.0, ..SimConfig::default() };
        let started = std::time::Instant::now();
        let e = replay_bounded(config, 0, vec![[0.0; 3]; 3600], StateHash::default()).await.err();
        assert!(
            matches!(e, Some(ApiError::Invalid { ref field, .. }) if field == "actions"),
            "{e:?}"
        );
        assert!(started.elapsed() < Duration::from_secs(1));
    }
}
