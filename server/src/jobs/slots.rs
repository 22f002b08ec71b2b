//! Job slots: at most `max` jobs (training runs and evaluations) at once, handed out in
//! order of arrival within each kind, a waiting evaluation before any waiting training.
//! An evaluation is short beside a training run, and a user (or a study, whose report
//! grows with every test) waits for it; behind a study's queue of 80 runs it would wait
//! for hours. A plain FIFO semaphore cannot say that.

use std::collections::VecDeque;
use std::sync::{Arc, Mutex};

use tokio::sync::oneshot;

/// What a job is, for its place in the queue.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JobKind {
    Training,
    Evaluation,
}

pub struct Slots {
    state: Mutex<State>,
}

struct State {
    free: usize,
    evaluations: VecDeque<oneshot::Sender<Slot>>,
    trainings: VecDeque<oneshot::Sender<Slot>>,
}

/// A held slot; dropping it hands it to the next waiting job (or frees it).
pub struct Slot {
    slots: Arc<Slots>,
}

impl Drop for Slot {
    fn drop(&mut self) {
        Slots::release(&self.slots);
    }
}

impl Slots {
    pub fn new(max: usize) -> Arc<Slots> {
        Arc::new(Slots {
            state: Mutex::new(State {
                free: max.max(1),
                evaluations: VecDeque::new(),
                trainings: VecDeque::new(),
            }),
        })
    }

    /// Waits for a slot. A slot is handed over inside the channel, so a waiter dropped
    /// after it was sent one gives it back through [`Slot`]'s drop.
    pub async fn acquire(self: &Arc<Self>, kind: JobKind) -> Slot {
        let rx = {
            let mut s = self.state.lock().unwrap_or_else(|p| p.into_inner());
            let ahead = match kind {
                JobKind::Evaluation => !s.evaluations.is_empty(),
                JobKind::Training => !s.evaluations.is_empty() || !s.trainings.is_empty(),
            };
            if s.free > 0 && !ahead {
                s.free -= 1;
                return Slot { slots: self.clone() };
            }
            let (tx, rx) = oneshot::channel();
            match kind {
                JobKind::Evaluation => s.evaluations.push_back(tx),
                JobKind::Training => s.trainings.push_back(tx),
            }
            rx
        };
        match rx.await {
            Ok(slot) => slot,
            // The sender is only dropped by `release` after a failed send, never unsent.
            Err(_) => unreachable!("a queued waiter's sender is kept until it is sent a slot"),
        }
    }

    fn release(slots: &Arc<Slots>) {
        let mut s = slots.state.lock().unwrap_or_else(|p| p.into_inner());
        loop {
            let next = match s.evaluations.pop_front() {
                Some(tx) => Some(tx),
                None => s.trainings.pop_front(),
            };
            let Some(tx) = next else {
                s.free += 1;
                return;
            };
            // A waiter that went away sends the slot back; its drop must not run `release`
            // under this lock, so it is forgotten (one reference to the process-long
            // `Slots` leaks) and the next waiter is tried.
            match tx.send(Slot { slots: slots.clone() }) {
                Ok(()) => return,
                Err(slot) => std::mem::forget(slot),
            }
        }
    }

    /// Slots free now, and jobs waiting (evaluations, trainings).
    #[cfg(test)]
    fn counts(&self) -> (usize, usize, usize) {
        let s = self.state.lock().unwrap_or_else(|p| p.into_inner());
        (s.free, s.evaluations.len(), s.trainings.len())
    }
}

#[cfg(test)]
mod tests {
    use std::sync::Mutex as StdMutex;

    use super::*;

    #[tokio::test]
    async fn a_waiting_evaluation_goes_before_waiting_trainings() {
        let slots = Slots::new(1);
        let order = Arc::new(StdMutex::new(Vec::new()));
        let first = slots.acquire(JobKind::Training).await;
        let mut tasks = Vec::new();
        for (name, kind) in [
            ("train 1", JobKind::Training),
            ("train 2", JobKind::Training),
            ("eval 1", JobKind::Evaluation),
            ("eval 2", JobKind::Evaluation),
        ] {
            let (s, o) = (slots.clone(), order.clone());
            tasks.push(tokio::spawn(async move {
                let _slot = s.acquire(kind).await;
                o.lock().unwrap().push(name);
                tokio::task::yield_now().await;
            }));
            // each is queued before the next arrives
            while slots.counts().1 + slots.counts().2 < tasks.len() {
                tokio::task::yield_now().await;
            }
        }
        assert_eq!(slots.counts(), (0, 2, 2));
        drop(first);
        for t in tasks {
            t.await.unwrap();
        }
        assert_eq!(*order.lock().unwrap(), ["eval 1", "eval 2", "train 1", "train 2"]);
        assert_eq!(slots.counts(), (1, 0, 0), "every slot came back");
    }

    #[tokio::test]
    async fn a_waiter_that_went_away_gives_its_slot_to_the_next() {
        let slots = Slots::new(1);
        let held = slots.acquire(JobKind::Training).await;
        let gone = tokio::spawn({
            let s = slots.clone();
            async move { s.acquire(JobKind::Evaluation).await }
        });
        while slots.counts().1 == 0 {
            tokio::task::yield_now().await;
        }
        gone.abort();
        let _ = gone.await;
        let next = tokio::spawn({
            let s = slots.clone();
            async move {
                let _slot = s.acquire(JobKind::Training).await;
            }
        });
        drop(held);
        next.await.unwrap();
        assert_eq!(slots.counts(), (1, 0, 0));
    }
}
