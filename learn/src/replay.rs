//! Replay buffers: the ring buffer B with optional prioritized experience replay
//! over a sum tree (MCTD3, V-A 1), and the same structure, uniform, as the
//! mandatory-sampling buffer B_v.

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::state::{Reader, StateError, Writer};

/// One step of experience, in the simulator's own units so that it does not
/// depend on the observation mode. Actions are normalised to [-1, 1]^3 by
/// [`crate::nets::ActionScale`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Transition {
    pub obs: [f32; 6],
    /// The normalised action executed on the step before this one (zeros on the first step).
    pub prev_action: [f32; 3],
    /// The normalised action executed.
    pub action: [f32; 3],
    pub reward: f32,
    pub next_obs: [f32; 6],
    /// The episode ended on this step (terminated or truncated: both end with eq. 9's reward).
    pub done: bool,
    /// An advisor's (smoothed) action replaced the policy's on this step.
    pub advised: bool,
    /// The normalised action the policy would have taken, for eq. 14's |A_e|.
    pub policy_action: [f32; 3],
}

impl Transition {
    /// The same step reflected in the world's x-z plane (y -> -y): the relative position
    /// and velocity's y (state indices 1 and 4) and every action's y change sign; the
    /// reward and D_t, which depend only on distances, do not. Scenario B and the test
    /// runs are symmetric under this reflection (random turn phase, symmetric lateral
    /// start offset and wind), so the reflected step is as likely as the real one (up to
    /// the rotors' spin directions, whose yaw torques the attitude controller cancels).
    pub fn mirrored_y(&self) -> Self {
        let state = |mut s: [f32; 6]| {
            s[1] = -s[1];
            s[4] = -s[4];
            s
        };
        let action = |mut a: [f32; 3]| {
            a[1] = -a[1];
            a
        };
        Transition {
            obs: state(self.obs),
            prev_action: action(self.prev_action),
            action: action(self.action),
            next_obs: state(self.next_obs),
            policy_action: action(self.policy_action),
            ..*self
        }
    }

    fn write(&self, w: &mut Writer) {
        w.f32s(&self.obs);
        w.f32s(&self.prev_action);
        w.f32s(&self.action);
        w.f32s(&[self.reward]);
        w.f32s(&self.next_obs);
        w.u8(self.done as u8 | (self.advised as u8) << 1);
        w.f32s(&self.policy_action);
    }
    fn read(r: &mut Reader) -> Result<Self, StateError> {
        let mut t = Transition::default();
        r.f32s_into(&mut t.obs)?;
        r.f32s_into(&mut t.prev_action)?;
        r.f32s_into(&mut t.action)?;
        let mut rw = [0.0];
        r.f32s_into(&mut rw)?;
        t.reward = rw[0];
        r.f32s_into(&mut t.next_obs)?;
        let flags = r.u8()?;
        t.done = flags & 1 != 0;
        t.advised = flags & 2 != 0;
        r.f32s_into(&mut t.policy_action)?;
        Ok(t)
    }
}

/// A binary sum tree over `capacity` leaves: O(log n) update and prefix-sum search.
#[derive(Clone, Debug)]
pub struct SumTree {
    capacity: usize,
    nodes: Vec<f64>,
}

impl SumTree {
    pub fn new(capacity: usize) -> Self {
        let capacity = capacity.next_power_of_two();
        Self { capacity, nodes: vec![0.0; 2 * capacity] }
    }
    pub fn total(&self) -> f64 {
        self.nodes[1]
    }
    pub fn get(&self, i: usize) -> f64 {
        self.nodes[self.capacity + i]
    }
    pub fn set(&mut self, i: usize, value: f64) {
        let mut n = self.capacity + i;
        self.nodes[n] = value;
        while n > 1 {
            n /= 2;
            self.nodes[n] = self.nodes[2 * n] + self.nodes[2 * n + 1];
        }
    }
    /// The leaf whose cumulative range contains `mass` (0 <= mass < total).
    pub fn find(&self, mut mass: f64) -> usize {
        let mut n = 1;
        while n < self.capacity {
            let left = self.nodes[2 * n];
            if mass < left || self.nodes[2 * n + 1] <= 0.0 {
                n *= 2;
            } else {
                mass -= left;
                n = 2 * n + 1;
            }
        }
        n - self.capacity
    }
}

/// A ring buffer; prioritized (PER, Schaul et al.) when `alpha` is set, uniform otherwise.
#[derive(Clone, Debug)]
pub struct ReplayBuffer {
    capacity: usize,
    items: Vec<Transition>,
    next: usize,
    per: Option<Per>,
}

#[derive(Clone, Debug)]
struct Per {
    alpha: f64,
    epsilon: f64,
    tree: SumTree,
    max_priority: f64,
}

/// Indices drawn from a buffer and their importance-sampling weights (1 when uniform).
pub struct Drawn {
    pub indices: Vec<usize>,
    pub weights: Vec<f32>,
}

impl ReplayBuffer {
    pub fn uniform(capacity: usize) -> Self {
        Self { capacity, items: Vec::new(), next: 0, per: None }
    }
    pub fn prioritized(capacity: usize, alpha: f64, epsilon: f64) -> Self {
        Self {
            per: Some(Per { alpha, epsilon, tree: SumTree::new(capacity), max_priority: 1.0 }),
            ..Self::uniform(capacity)
        }
    }
    pub fn len(&self) -> usize {
        self.items.len()
    }
    pub fn is_empty(&self) -> bool {
        self.items.is_empty()
    }
    pub fn get(&self, i: usize) -> &Transition {
        &self.items[i]
    }

    /// Adds a transition; under PER it gets the largest priority seen so far.
    pub fn push(&mut self, t: Transition) {
        let i = self.next;
        if self.items.len() < self.capacity {
            self.items.push(t);
        } else {
            self.items[i] = t;
        }
        self.next = (i + 1) % self.capacity;
        if let Some(p) = &mut self.per {
            let v = p.max_priority.powf(p.alpha);
            p.tree.set(i, v);
        }
    }

    /// Draws `n` indices: stratified over the sum tree under PER, uniform otherwise.
    /// `beta` is PER's importance-sampling exponent.
    pub fn sample(&self, n: usize, beta: f64, rng: &mut ChaCha8Rng) -> Drawn {
        let len = self.items.len();
        let mut indices = Vec::with_capacity(n);
        let mut weights = Vec::with_capacity(n);
        match &self.per {
            Some(p) if p.tree.total() > 0.0 => {
                let total = p.tree.total();
                let seg = total / n as f64;
                let mut raw = Vec::with_capacity(n);
                for k in 0..n {
                    let mass = (k as f64 + rng.random::<f64>()) * seg;
                    let i = p.tree.find(mass.min(total * (1.0 - 1e-12))).min(len - 1);
                    let prob = p.tree.get(i) / total;
                    raw.push((len as f64 * prob.max(1e-12)).powf(-beta));
                    indices.push(i);
                }
                let max = raw.iter().cloned().fold(0.0, f64::max).max(1e-12);
                weights.extend(raw.iter().map(|w| (w / max) as f32));
            }
            _ => {
                for _ in 0..n {
                    indices.push(rng.random_range(0..len));
                    weights.push(1.0);
                }
            }
        }
        Drawn { indices, weights }
    }

    /// Sets the priorities of drawn transitions from their TD errors (no-op when uniform).
    pub fn update_priorities(&mut self, indices: &[usize], td_errors: &[f32]) {
        if let Some(p) = &mut self.per {
            for (&i, &d) in indices.iter().zip(td_errors) {
                let prio = d.abs() as f64 + p.epsilon;
                p.max_priority = p.max_priority.max(prio);
                p.tree.set(i, prio.powf(p.alpha));
            }
        }
    }

    pub(crate) fn write(&self, w: &mut Writer) {
        w.u64(self.capacity as u64);
        w.u64(self.next as u64);
        w.u64(self.items.len() as u64);
        for t in &self.items {
            t.write(w);
        }
        match &self.per {
            None => w.u8(0),
            Some(p) => {
                w.u8(1);
                w.f64s(&[p.alpha, p.epsilon, p.max_priority]);
                let leaves: Vec<f64> = (0..self.items.len()).map(|i| p.tree.get(i)).collect();
                w.f64s(&leaves);
            }
        }
    }

    pub(crate) fn read(r: &mut Reader) -> Result<Self, StateError> {
        let capacity = r.u64()? as usize;
        let next = r.u64()? as usize;
        let len = r.u64()? as usize;
        if capacity == 0 || len > capacity || next >= capacity.max(1) || len > r.remaining() {
            return Err(StateError::Corrupt("replay buffer header".into()));
        }
        let mut items = Vec::with_capacity(len);
        for _ in 0..len {
            items.push(Transition::read(r)?);
        }
        let per = match r.u8()? {
            0 => None,
            1 => {
                let mut head = [0.0; 3];
                r.f64s_into(&mut head)?;
                let mut leaves = vec![0.0; len];
                r.f64s_into(&mut leaves)?;
                let mut tree = SumTree::new(capacity);
                for (i, v) in leaves.into_iter().enumerate() {
                    tree.set(i, v);
                }
                Some(Per { alpha: head[0], epsilon: head[1], tree, max_priority: head[2] })
            }
            _ => return Err(StateError::Corrupt("replay buffer kind".into())),
        };
        Ok(Self { capacity, items, next, per })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn mirroring_flips_every_y_and_nothing_else() {
        let t = Transition {
            obs: [1.0, 2.0, 3.0, 4.0, 5.0, 0.5],
            prev_action: [0.1, 0.2, 0.3],
            action: [0.4, -0.5, 0.6],
            reward: -1.5,
            next_obs: [1.1, -2.1, 3.1, 4.1, -5.1, 0.6],
            done: true,
            advised: true,
            policy_action: [0.7, 0.8, -0.9],
        };
        let m = t.mirrored_y();
        assert_eq!(m.obs, [1.0, -2.0, 3.0, 4.0, -5.0, 0.5]);
        assert_eq!(m.next_obs, [1.1, 2.1, 3.1, 4.1, 5.1, 0.6]);
        assert_eq!(
            (m.prev_action, m.action, m.policy_action),
            ([0.1, -0.2, 0.3], [0.4, 0.5, 0.6], [0.7, -0.8, -0.9])
        );
        assert_eq!((m.reward, m.done, m.advised), (t.reward, t.done, t.advised));
        assert_eq!(m.mirrored_y(), t);
    }

    #[test]
    fn sum_tree_finds_prefix_ranges() {
        let mut t = SumTree::new(5);
        for (i, v) in [1.0, 0.0, 3.0, 2.0, 4.0].into_iter().enumerate() {
            t.set(i, v);
        }
        assert_eq!(t.total(), 10.0);
        assert_eq!(t.find(0.5), 0);
        assert_eq!(t.find(1.0), 2);
        assert_eq!(t.find(3.9), 2);
        assert_eq!(t.find(4.0), 3);
        assert_eq!(t.find(9.99), 4);
    }

    #[test]
    fn per_draws_in_proportion_to_priority_and_weights_correct_for_it() {
        let mut b = ReplayBuffer::prioritized(4, 1.0, 0.0);
        for _ in 0..4 {
            b.push(Transition::default());
        }
        b.update_priorities(&[0, 1, 2, 3], &[1.0, 1.0, 1.0, 7.0]);
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let mut counts = [0; 4];
        let mut w3 = 0.0;
        for _ in 0..1000 {
            let d = b.sample(10, 1.0, &mut rng);
            for (k, &i) in d.indices.iter().enumerate() {
                counts[i] += 1;
                if i == 3 {
                    w3 = d.weights[k];
                }
            }
        }
        let share = counts[3] as f64 / 10_000.0;
        assert!((share - 0.7).abs() < 0.03, "{counts:?}");
        // w ~ (N p)^-beta, normalised by the max: 0.1 / 0.7 for the frequent one.
        assert!((w3 as f64 - 0.1 / 0.7).abs() < 1e-4, "{w3}");
    }

    #[test]
    fn ring_buffer_overwrites_oldest_and_round_trips() {
        let mut b = ReplayBuffer::prioritized(3, 0.6, 1e-3);
        for k in 0..5 {
            b.push(Transition { reward: k as f32, ..Default::default() });
        }
        assert_eq!(b.len(), 3);
        let rewards: Vec<f32> = (0..3).map(|i| b.get(i).reward).collect();
        assert_eq!(rewards, vec![3.0, 4.0, 2.0]);
        b.update_priorities(&[1], &[5.0]);
        let mut w = Writer::default();
        b.write(&mut w);
        let bytes = w.into_bytes();
        let back = ReplayBuffer::read(&mut Reader::new(&bytes)).unwrap();
        let mut r1 = ChaCha8Rng::seed_from_u64(3);
        let mut r2 = ChaCha8Rng::seed_from_u64(3);
        assert_eq!(b.sample(8, 0.5, &mut r1).indices, back.sample(8, 0.5, &mut r2).indices);
        assert!(ReplayBuffer::read(&mut Reader::new(&bytes[..bytes.len() - 3])).is_err());
    }
}
