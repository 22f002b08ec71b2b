//! The landing MDP (section III) as a Gymnasium-like environment:
//! `reset(seed)` and `step(action)` returning observation, reward,
//! terminated, truncated and an info record with the true poses.

use rapier3d::math::Vector;
use serde::{Deserialize, Serialize};

use crate::config::{ConfigError, Ending, SimConfig};
use crate::fmath;
use crate::hash::{StateHash, StateHasher};
use crate::perception::{ExactPerception, Perception, PerceptionSnapshot, RelativeState};
use crate::quadrotor::{FlightController, KinematicState};
use crate::reward::{RewardState, RewardTerms, Terminal};
use crate::rng::{SimRng, Stream};
use crate::trajectory::{UgvMotion, UgvPlanarState};
use crate::wind::WindProcess;
use crate::world::{Contacts, SimWorld};

/// The 6-D state of III-1: (dx, dy, dz, dvx, dvy, D_t), UAV minus LP, world frame.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Observation {
    pub values: [f32; 6],
    /// The LP's own horizontal velocity, world frame, as the vision system's velocity
    /// estimator gives it (exact with `ExactPerception`). Not part of the 6-D state: a
    /// controller may use it to express its command relative to the LP.
    #[serde(default)]
    pub lp_velocity_mps: [f32; 2],
}

impl Observation {
    pub const DIM: usize = 6;
}

/// The 3-D velocity action of III-2: reference velocities in the world frame.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Action {
    pub vx_mps: f32,
    pub vy_mps: f32,
    pub vz_mps: f32,
}

impl Action {
    pub const DIM: usize = 3;
    pub fn new(vx_mps: f32, vy_mps: f32, vz_mps: f32) -> Self {
        Self { vx_mps, vy_mps, vz_mps }
    }
}

/// How an episode ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    /// Paper ending: reached h above the LP within d_in. Contact ending: rests on the LP.
    Landed,
    /// Paper ending: reached h above the LP but farther than d_in from its centre.
    OffCenter,
    /// Horizontal distance exceeded d_lim.
    Lost,
    /// Contact ending: hit the vehicle's side or the LP's edge and did not rest on it.
    HitEdge,
    /// Touched the ground.
    Missed,
    /// Time limit reached (the episode is truncated, not terminated).
    Timeout,
}

impl Outcome {
    pub fn is_success(&self) -> bool {
        matches!(self, Outcome::Landed)
    }
    pub fn as_str(&self) -> &'static str {
        match self {
            Outcome::Landed => "landed",
            Outcome::OffCenter => "off_center",
            Outcome::Lost => "lost",
            Outcome::HitEdge => "hit_edge",
            Outcome::Missed => "missed",
            Outcome::Timeout => "timeout",
        }
    }
}

/// Pose and velocity of a body, world frame.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct BodyState {
    pub position_m: [f32; 3],
    pub velocity_mps: [f32; 3],
    pub rotation_xyzw: [f32; 4],
    pub yaw_rad: f32,
}

/// Everything a renderer or a metric needs about one step; true values.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct StepInfo {
    pub t_s: f32,
    pub step_idx: u32,
    pub uav: BodyState,
    pub ugv: BodyState,
    pub lp_center_m: [f32; 3],
    pub wind_mps: [f32; 3],
    /// The action after clipping to the limits (before wind).
    pub commanded_velocity_mps: [f32; 3],
    pub truth: RelativeState,
    pub distance_m: f32,
    pub relative_speed_mps: f32,
    pub reward_terms: RewardTerms,
    pub n_approach: u32,
    pub motor_thrusts_n: [f32; 4],
    /// Where the UAV came down, in the LP frame (x along the UGV's heading), on the terminal step.
    pub landing_point_lp_m: Option<[f32; 2]>,
    pub outcome: Option<Outcome>,
    /// Running hash of the whole trajectory so far (hex in JSON), for replay checks.
    pub state_hash: StateHash,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StepResult {
    pub observation: Observation,
    pub reward: f32,
    pub terminated: bool,
    pub truncated: bool,
    pub info: StepInfo,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EnvError {
    #[error("the episode is over; call reset(seed) first")]
    EpisodeOver,
    #[error("action component `{0}` is not a finite number")]
    NonFiniteAction(&'static str),
}

/// Settling time after first contact before the contact ending decides.
const TOUCHDOWN_SETTLE_S: f32 = 0.5;

pub struct LandingEnv {
    cfg: SimConfig,
    world: SimWorld,
    ugv: UgvMotion,
    wind: WindProcess,
    fc: FlightController,
    reward: RewardState,
    perception: Box<dyn Perception>,
    seed: u64,
    t_s: f32,
    step_idx: u32,
    done: bool,
    hasher: StateHasher,
    last_wind_mps: [f32; 3],
    touchdown_s: Option<f32>,
    ever_touched: Contacts,
}

impl LandingEnv {
    pub fn new(cfg: SimConfig) -> Result<Self, ConfigError> {
        Self::with_perception(cfg, Box::new(ExactPerception))
    }

    /// The environment of `cfg` seen through the perception `maker` builds for it.
    pub fn seen_through(
        cfg: SimConfig,
        maker: &dyn crate::perception::MakePerception,
    ) -> Result<Self, ConfigError> {
        let perception = maker.make(&cfg)?;
        Self::with_perception(cfg, perception)
    }

    pub fn with_perception(
        cfg: SimConfig,
        perception: Box<dyn Perception>,
    ) -> Result<Self, ConfigError> {
        cfg.validate()?;
        let (fx, fy) = cfg.camera.footprint_half_extents_m(cfg.start.height_above_lp_m);
        let reach = cfg.start.behind_max_m.abs().max(cfg.start.behind_min_m.abs());
        if reach > fx || cfg.start.lateral_max_m > fy {
            return Err(ConfigError::new(
                "start",
                format!("start offsets up to ({reach}, {}) m leave the camera's view of +-({fx:.2}, {fy:.2}) m", cfg.start.lateral_max_m),
            ));
        }
        let ugv = UgvMotion::new(&cfg.trajectory, 0);
        let world = SimWorld::new(&cfg, ugv.state(), Vector::new(0.0, 0.0, 4.0), 0.0);
        let mut env = LandingEnv {
            wind: WindProcess::new(&cfg.wind, 0),
            fc: FlightController::new(&cfg.uav),
            cfg,
            world,
            ugv,
            reward: RewardState::default(),
            perception,
            seed: 0,
            t_s: 0.0,
            step_idx: 0,
            done: true,
            hasher: StateHasher::default(),
            last_wind_mps: [0.0; 3],
            touchdown_s: None,
            ever_touched: Contacts::default(),
        };
        env.reset(0);
        Ok(env)
    }

    pub fn config(&self) -> &SimConfig {
        &self.cfg
    }
    pub fn control_dt_s(&self) -> f32 {
        1.0 / self.cfg.control_hz
    }
    pub fn seed(&self) -> u64 {
        self.seed
    }
    pub fn is_done(&self) -> bool {
        self.done
    }
    pub fn state_hash(&self) -> StateHash {
        self.hasher.state_hash()
    }
    /// What the perception saw on the last reset or step (`None` for the exact state).
    pub fn perception_snapshot(&self) -> Option<&PerceptionSnapshot> {
        self.perception.snapshot()
    }
    pub fn perception_name(&self) -> &'static str {
        self.perception.name()
    }

    /// Starts a new episode; everything random in it derives from `seed`.
    pub fn reset(&mut self, seed: u64) -> Observation {
        self.seed = seed;
        self.ugv = UgvMotion::new(&self.cfg.trajectory, seed);
        self.wind = WindProcess::new(&self.cfg.wind, seed);
        let mut rng = SimRng::new(seed, Stream::Start);
        let s = &self.cfg.start;
        let behind = rng.uniform(s.behind_min_m, s.behind_max_m);
        let lateral = rng.uniform(-s.lateral_max_m, s.lateral_max_m);
        let u = *self.ugv.state();
        let (c, sn) = (fmath::cos(u.yaw_rad), fmath::sin(u.yaw_rad));
        let uav_pos = Vector::new(
            u.x_m - behind * c - lateral * sn,
            u.y_m - behind * sn + lateral * c,
            self.cfg.ugv.lp_top_z_m() + s.height_above_lp_m,
        );
        self.world = SimWorld::new(&self.cfg, &u, uav_pos, u.yaw_rad);
        self.fc.reset(u.yaw_rad);
        self.reward.reset();
        self.perception.reset(seed);
        self.t_s = 0.0;
        self.step_idx = 0;
        self.done = false;
        self.hasher = StateHasher::default();
        self.hasher.write_u32(seed as u32);
        self.hasher.write_u32((seed >> 32) as u32);
        self.last_wind_mps = [0.0; 3];
        self.touchdown_s = None;
        self.ever_touched = Contacts::default();
        let info = self.info();
        self.perception.observe(&info, &self.cfg.reward)
    }

    fn relative_state(&self) -> RelativeState {
        let uav = self.world.uav();
        let p = uav.translation();
        let v = uav.linvel();
        let u = self.ugv.state();
        let (vx, vy) = u.velocity_mps();
        RelativeState {
            dx_m: p.x - u.x_m,
            dy_m: p.y - u.y_m,
            dz_m: p.z - self.cfg.ugv.lp_top_z_m(),
            dvx_mps: v.x - vx,
            dvy_mps: v.y - vy,
            lp_velocity_mps: [vx, vy],
        }
    }

    fn clip_action(&self, a: Action) -> Result<Vector, EnvError> {
        for (name, v) in [("vx_mps", a.vx_mps), ("vy_mps", a.vy_mps), ("vz_mps", a.vz_mps)] {
            if !v.is_finite() {
                return Err(EnvError::NonFiniteAction(name));
            }
        }
        let l = &self.cfg.action_limits;
        Ok(Vector::new(
            a.vx_mps.clamp(-l.max_horizontal_mps, l.max_horizontal_mps),
            a.vy_mps.clamp(-l.max_horizontal_mps, l.max_horizontal_mps),
            a.vz_mps.clamp(-l.max_vertical_mps, l.max_vertical_mps),
        ))
    }

    /// Advances one control step (physics_hz / control_hz physics steps).
    pub fn step(&mut self, action: Action) -> Result<StepResult, EnvError> {
        if self.done {
            return Err(EnvError::EpisodeOver);
        }
        let command = self.clip_action(action)?;
        let dt = 1.0 / self.cfg.physics_hz;
        let contact_ending = self.cfg.ending == Ending::Contact;
        let mut contact_outcome = None;
        for _ in 0..self.cfg.substeps() {
            let wind = self.wind.sample(self.t_s);
            self.last_wind_mps = wind;
            let setpoint = command + Vector::from(wind);
            let body = self.world.uav();
            let ks = KinematicState {
                velocity_mps: body.linvel(),
                rotation: *body.rotation(),
                angvel_body_rps: body.rotation().inverse() * body.angvel(),
            };
            let wrench = if self.touchdown_s.is_some() {
                self.fc.wrench(&ks) // disarmed: drag only
            } else {
                self.fc.update(&ks, setpoint, dt)
            };
            let ugv_next = self.ugv.step(dt);
            self.world.step(&wrench, &ugv_next);
            self.t_s += dt;
            if contact_ending {
                contact_outcome = self.update_touchdown();
                if contact_outcome.is_some() {
                    break;
                }
            }
        }
        self.step_idx += 1;
        let truth = self.relative_state();
        let d = truth.horizontal_distance_m();
        let rc = &self.cfg.reward;
        let outcome = if let Some(o) = contact_outcome {
            Some(o)
        } else if d > rc.d_lim_m {
            Some(Outcome::Lost)
        } else if !contact_ending && truth.dz_m <= rc.h_m {
            Some(if d <= rc.d_in_m { Outcome::Landed } else { Outcome::OffCenter })
        } else if self.world.uav().translation().z < 0.5 * self.cfg.uav.half_extents_m[2] {
            Some(Outcome::Missed)
        } else if self.t_s >= self.cfg.time_limit_s - 1e-4 {
            Some(Outcome::Timeout)
        } else {
            None
        };
        let terminal = match outcome {
            None => Terminal::No,
            Some(o) if o.is_success() && d <= rc.d_in_m => Terminal::Landed,
            Some(_) => Terminal::Failed,
        };
        let terms = self.reward.step(rc, d, truth.horizontal_speed_mps(), terminal);
        self.done = outcome.is_some();
        let mut info = self.build_info(command, truth, terms, outcome);
        let h = &mut self.hasher;
        h.write_f32s(&info.uav.position_m);
        h.write_f32s(&info.uav.velocity_mps);
        h.write_f32s(&info.uav.rotation_xyzw);
        h.write_f32s(&info.ugv.position_m[..2]);
        h.write_f32(info.ugv.yaw_rad);
        h.write_f32(terms.total);
        info.state_hash = h.state_hash();
        let observation = self.perception.observe(&info, &self.cfg.reward);
        Ok(StepResult {
            observation,
            reward: terms.total,
            terminated: outcome.is_some_and(|o| o != Outcome::Timeout),
            truncated: outcome == Some(Outcome::Timeout),
            info,
        })
    }

    /// Contact ending: disarm at first contact, decide after settling.
    fn update_touchdown(&mut self) -> Option<Outcome> {
        let c = self.world.contacts();
        self.ever_touched.lp |= c.lp;
        self.ever_touched.chassis |= c.chassis;
        self.ever_touched.ground |= c.ground;
        match self.touchdown_s {
            None if c.any() => {
                self.fc.disarm();
                self.touchdown_s = Some(self.t_s);
                None
            }
            Some(t0) if self.t_s - t0 >= TOUCHDOWN_SETTLE_S => {
                let p = self.landing_point_lp();
                let g = &self.cfg.ugv;
                let over_lp = p[0].abs() <= 0.5 * g.lp_length_m && p[1].abs() <= 0.5 * g.lp_width_m;
                Some(if c.lp && over_lp && !c.ground {
                    Outcome::Landed
                } else if self.ever_touched.ground {
                    Outcome::Missed
                } else {
                    Outcome::HitEdge
                })
            }
            _ => None,
        }
    }

    /// The UAV's horizontal position in the LP frame (x along the UGV's heading).
    fn landing_point_lp(&self) -> [f32; 2] {
        let p = self.world.uav().translation();
        let u = self.ugv.state();
        let (dx, dy) = (p.x - u.x_m, p.y - u.y_m);
        let (c, s) = (fmath::cos(u.yaw_rad), fmath::sin(u.yaw_rad));
        [c * dx + s * dy, -s * dx + c * dy]
    }

    /// The true state now, e.g. right after `reset` (no action, no reward yet).
    pub fn info(&self) -> StepInfo {
        let mut info =
            self.build_info(Vector::ZERO, self.relative_state(), RewardTerms::default(), None);
        info.state_hash = self.hasher.state_hash();
        info
    }

    fn build_info(
        &self,
        command: Vector,
        truth: RelativeState,
        terms: RewardTerms,
        outcome: Option<Outcome>,
    ) -> StepInfo {
        let uav = body_state(self.world.uav());
        let u: UgvPlanarState = *self.ugv.state();
        let (vx, vy) = u.velocity_mps();
        let half_yaw = 0.5 * u.yaw_rad;
        let ugv = BodyState {
            position_m: [u.x_m, u.y_m, 0.0],
            velocity_mps: [vx, vy, 0.0],
            rotation_xyzw: [0.0, 0.0, fmath::sin(half_yaw), fmath::cos(half_yaw)],
            yaw_rad: u.yaw_rad,
        };
        let landed_somewhere =
            matches!(outcome, Some(o) if o != Outcome::Lost && o != Outcome::Timeout);
        StepInfo {
            t_s: self.t_s,
            step_idx: self.step_idx,
            uav,
            ugv,
            lp_center_m: [u.x_m, u.y_m, self.cfg.ugv.lp_top_z_m()],
            wind_mps: self.last_wind_mps,
            commanded_velocity_mps: command.to_array(),
            truth,
            distance_m: truth.horizontal_distance_m(),
            relative_speed_mps: truth.horizontal_speed_mps(),
            reward_terms: terms,
            n_approach: self.reward.n_approach(),
            motor_thrusts_n: self.fc.motor_thrusts_n(),
            landing_point_lp_m: landed_somewhere.then(|| self.landing_point_lp()),
            outcome,
            state_hash: StateHash::default(),
        }
    }
}

fn body_state(b: &rapier3d::dynamics::RigidBody) -> BodyState {
    let q = b.rotation();
    let fwd = *q * Vector::X;
    BodyState {
        position_m: b.translation().to_array(),
        velocity_mps: b.linvel().to_array(),
        rotation_xyzw: [q.x, q.y, q.z, q.w],
        yaw_rad: fmath::atan2(fwd.y, fwd.x),
    }
}
