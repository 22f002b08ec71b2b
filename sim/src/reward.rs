//! The reward of the paper's section III, eq. 7-10, with every constant in
//! [`RewardConfig`]. The paper gives no values for d_in, d_out, d_lim, dv_in or
//! the weights; ours are chosen for the LP of 0.8 m x 0.6 m and written below.
//!
//! Readings of ambiguous text, chosen on purpose:
//! - **D_t** (III-4): "set to -1 if the distance is larger than d_in"; we set it
//!   to 0 otherwise. Eq. 7 then gives -1 in the (d_in, d_out] band and -1 - d_t
//!   beyond d_out.
//! - **n_approach**: counts consecutive steps with d_t <= d_in, capped at 5
//!   ("maximum of 5"). "Resets to 1 when the limit is exceeded" is read as: on a
//!   step outside d_in the count restarts, so the next step inside is worth 1 again.
//! - **dv_t** (eq. 8) is written as a sum of squares; we use its square root, the
//!   speed of the UAV relative to the LP, so that it has the units of dv_in.
//! - **r_land** (eq. 9) applies only on the terminal step (the text: "in the
//!   termination steps"); non-terminal steps get 0. Its two forms differ: the text
//!   says 200 - d_t, eq. 9 says 200 d_in - 200 d_t. Default: eq. 9 as printed
//!   ([`LandRewardForm::Equation9`]), which rewards precision much more strongly;
//!   the text's form is [`LandRewardForm::Text`].
//!
//! Not in the paper: [`RewardConfig::step_cost`], subtracted from every step's total
//! (default 0, the paper's reward). Eq. 7 and 8 pay up to about +2 per step while the
//! UAV hovers centred over the LP at any height, which at gamma = 0.99 is worth more
//! (~150-200) than the at most 200 d_in = 50 of landing (eq. 9 as printed): a learner
//! that finds this out stops landing. A step cost of about the largest per-step
//! shaping makes hovering worth nothing, so ending the episode with a landing pays.
//!
//! Also not in the paper: [`RewardConfig::landed_gain`], a factor on the first branch of
//! eq. 9 only (the reward of a landing within d_in; default 1, the paper's). It makes a
//! centred landing worth more than hovering without touching the -200 of a failure, so
//! diving off-centre gets no cheaper, and it keeps eq. 9's slope: each centimetre off the
//! centre costs `landed_gain` x 2 at landing.

use serde::{Deserialize, Serialize};

use crate::config::{check_range, ConfigError};

/// Which of the paper's two forms of the landing reward to use.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum LandRewardForm {
    /// r_land = 200 d_in - 200 d_t (eq. 9 as printed).
    #[default]
    Equation9,
    /// r_land = 200 - d_t (the sentence before eq. 9).
    Text,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RewardConfig {
    /// Tracking success radius; also the landing success radius. 0.25 m keeps a
    /// landing inside the 0.6 m width of the LP with the UAV's own footprint.
    pub d_in_m: f32,
    /// Outer edge of the "safe tracking" band of eq. 7.
    pub d_out_m: f32,
    /// Horizontal distance beyond which the UGV is lost and the episode ends.
    pub d_lim_m: f32,
    /// Relative speed under which velocity tracking counts as good (eq. 8).
    pub dv_in_mps: f32,
    /// Cap of the n_approach counter (III-4: 5).
    pub n_approach_max: u32,
    /// Height above the LP at which the episode ends (VI-B: 0.2 m).
    pub h_m: f32,
    /// Weights of eq. 10.
    pub w_dist: f32,
    pub w_velo: f32,
    pub w_land: f32,
    /// Magnitude of the landing reward and penalty of eq. 9 (200).
    pub land_scale: f32,
    pub land_form: LandRewardForm,
    /// Subtracted from every step's reward (not in the paper; 0 = the paper's eq. 10).
    pub step_cost: f32,
    /// Factor on eq. 9's reward for a landing within d_in, not on its failure penalty
    /// (not in the paper; 1 = the paper's eq. 9).
    pub landed_gain: f32,
}

impl Default for RewardConfig {
    fn default() -> Self {
        Self {
            d_in_m: 0.25,
            d_out_m: 1.0,
            d_lim_m: 4.0,
            dv_in_mps: 0.3,
            n_approach_max: 5,
            h_m: 0.2,
            w_dist: 1.0,
            w_velo: 0.5,
            w_land: 1.0,
            land_scale: 200.0,
            land_form: LandRewardForm::Equation9,
            step_cost: 0.0,
            landed_gain: 1.0,
        }
    }
}

impl RewardConfig {
    pub(crate) fn validate(&self) -> Result<(), ConfigError> {
        check_range("reward.d_in_m", self.d_in_m, 0.01, 5.0)?;
        check_range("reward.d_out_m", self.d_out_m, self.d_in_m, 20.0)?;
        check_range("reward.d_lim_m", self.d_lim_m, self.d_out_m, 100.0)?;
        check_range("reward.dv_in_mps", self.dv_in_mps, 0.0, 10.0)?;
        if self.n_approach_max == 0 || self.n_approach_max > 1000 {
            return Err(ConfigError::new("reward.n_approach_max", "must be within [1, 1000]"));
        }
        check_range("reward.h_m", self.h_m, 0.0, 5.0)?;
        check_range("reward.w_dist", self.w_dist, -1000.0, 1000.0)?;
        check_range("reward.w_velo", self.w_velo, -1000.0, 1000.0)?;
        check_range("reward.w_land", self.w_land, -1000.0, 1000.0)?;
        check_range("reward.land_scale", self.land_scale, 0.0, 1e6)?;
        check_range("reward.step_cost", self.step_cost, 0.0, 1000.0)?;
        check_range("reward.landed_gain", self.landed_gain, 0.0, 1000.0)
    }

    /// The warning indicator D_t of the state (III-1, III-4).
    pub fn warning_indicator(&self, d_m: f32) -> f32 {
        if d_m > self.d_in_m {
            -1.0
        } else {
            0.0
        }
    }
}

/// The three terms of eq. 10 before weighting, and the weighted total.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct RewardTerms {
    pub r_dist: f32,
    pub r_velo: f32,
    pub r_land: f32,
    pub total: f32,
}

/// What the terminal step of an episode looks like to the reward.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Terminal {
    /// Not a terminal step.
    No,
    /// The episode ended with a landing within d_in (eq. 9, first branch).
    Landed,
    /// The episode ended any other way (off centre, lost, crashed, timed out).
    Failed,
}

/// Per-episode reward state: the n_approach counter.
#[derive(Clone, Debug, Default)]
pub struct RewardState {
    n_approach: u32,
}

impl RewardState {
    pub fn reset(&mut self) {
        self.n_approach = 0;
    }
    pub fn n_approach(&self) -> u32 {
        self.n_approach
    }

    /// Reward of one step from the true horizontal distance `d_m` to the LP
    /// centre and the relative horizontal speed `dv_mps` (eq. 7-10).
    pub fn step(
        &mut self,
        cfg: &RewardConfig,
        d_m: f32,
        dv_mps: f32,
        terminal: Terminal,
    ) -> RewardTerms {
        if d_m <= cfg.d_in_m {
            self.n_approach = (self.n_approach + 1).min(cfg.n_approach_max);
        } else {
            self.n_approach = 0;
        }
        let n = self.n_approach.max(1) as f32;
        let d_t = cfg.warning_indicator(d_m);
        // eq. 7
        let r_dist = if d_m <= cfg.d_in_m {
            (cfg.d_in_m - d_m) * n
        } else if d_m <= cfg.d_out_m {
            d_t
        } else {
            d_t - d_m
        };
        // eq. 8
        let r_velo = if dv_mps <= cfg.dv_in_mps { (cfg.dv_in_mps - dv_mps) * n } else { -dv_mps };
        // eq. 9
        let r_land = match terminal {
            Terminal::No => 0.0,
            Terminal::Landed => {
                cfg.landed_gain
                    * match cfg.land_form {
                        LandRewardForm::Equation9 => {
                            cfg.land_scale * cfg.d_in_m - cfg.land_scale * d_m
                        }
                        LandRewardForm::Text => cfg.land_scale - d_m,
                    }
            }
            Terminal::Failed => -cfg.land_scale,
        };
        // eq. 10, less the (non-paper) step cost
        let total = cfg.w_dist * r_dist + cfg.w_velo * r_velo + cfg.w_land * r_land - cfg.step_cost;
        RewardTerms { r_dist, r_velo, r_land, total }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg() -> RewardConfig {
        RewardConfig::default()
    }
    fn close(a: f32, b: f32) -> bool {
        (a - b).abs() < 1e-5
    }

    #[test]
    fn eq7_inside_d_in_scales_with_n_approach_and_caps_at_5() {
        let c = cfg();
        let mut s = RewardState::default();
        let mut got = vec![];
        for _ in 0..7 {
            got.push(s.step(&c, 0.05, 0.0, Terminal::No).r_dist);
        }
        let base = c.d_in_m - 0.05;
        let want: Vec<f32> = [1., 2., 3., 4., 5., 5., 5.].iter().map(|n| base * n).collect();
        for (g, w) in got.iter().zip(&want) {
            assert!(close(*g, *w), "{got:?} vs {want:?}");
        }
        assert_eq!(s.n_approach(), 5);
    }

    #[test]
    fn eq7_leaving_d_in_resets_counter() {
        let c = cfg();
        let mut s = RewardState::default();
        s.step(&c, 0.1, 0.0, Terminal::No);
        s.step(&c, 0.1, 0.0, Terminal::No);
        assert_eq!(s.n_approach(), 2);
        s.step(&c, 0.5, 0.0, Terminal::No);
        assert_eq!(s.n_approach(), 0);
        let r = s.step(&c, 0.1, 0.0, Terminal::No);
        assert!(close(r.r_dist, c.d_in_m - 0.1));
    }

    #[test]
    fn eq7_band_between_d_in_and_d_out_gives_warning_indicator() {
        let c = cfg();
        let r = RewardState::default().step(&c, 0.6, 0.0, Terminal::No);
        assert!(close(r.r_dist, -1.0));
        // the boundary d = d_out belongs to this band
        let r = RewardState::default().step(&c, c.d_out_m, 0.0, Terminal::No);
        assert!(close(r.r_dist, -1.0));
    }

    #[test]
    fn eq7_beyond_d_out_penalises_distance() {
        let c = cfg();
        let r = RewardState::default().step(&c, 2.5, 0.0, Terminal::No);
        assert!(close(r.r_dist, -1.0 - 2.5));
    }

    #[test]
    fn eq8_both_branches() {
        let c = cfg();
        let mut s = RewardState::default();
        let r = s.step(&c, 0.1, 0.1, Terminal::No); // n = 1
        assert!(close(r.r_velo, c.dv_in_mps - 0.1));
        let r = s.step(&c, 0.1, 0.1, Terminal::No); // n = 2
        assert!(close(r.r_velo, (c.dv_in_mps - 0.1) * 2.0));
        let r = s.step(&c, 0.1, 0.9, Terminal::No);
        assert!(close(r.r_velo, -0.9));
        // outside d_in, n_approach is 0 but the factor used is 1
        let r = RewardState::default().step(&c, 2.0, 0.0, Terminal::No);
        assert!(close(r.r_velo, c.dv_in_mps));
    }

    #[test]
    fn eq9_landing_reward_forms_and_penalty() {
        let mut c = cfg();
        let r = RewardState::default().step(&c, 0.1, 0.0, Terminal::Landed);
        assert!(close(r.r_land, 200.0 * c.d_in_m - 200.0 * 0.1));
        c.land_form = LandRewardForm::Text;
        let r = RewardState::default().step(&c, 0.1, 0.0, Terminal::Landed);
        assert!(close(r.r_land, 200.0 - 0.1));
        let r = RewardState::default().step(&c, 0.1, 0.0, Terminal::Failed);
        assert!(close(r.r_land, -200.0));
        let r = RewardState::default().step(&c, 0.1, 0.0, Terminal::No);
        assert!(close(r.r_land, 0.0));
    }

    #[test]
    fn landed_gain_scales_only_the_landing_branch_of_eq9() {
        let c = RewardConfig { landed_gain: 4.0, ..cfg() };
        let landed = RewardState::default().step(&c, 0.1, 0.0, Terminal::Landed);
        assert!(close(landed.r_land, 4.0 * (200.0 * c.d_in_m - 200.0 * 0.1)));
        let failed = RewardState::default().step(&c, 0.1, 0.0, Terminal::Failed);
        assert!(close(failed.r_land, -200.0));
        let step = RewardState::default().step(&c, 0.1, 0.0, Terminal::No);
        assert!(close(
            step.total,
            RewardState::default().step(&cfg(), 0.1, 0.0, Terminal::No).total
        ));
        assert!(RewardConfig { landed_gain: -1.0, ..cfg() }.validate().is_err());
    }

    #[test]
    fn eq10_weights_the_terms() {
        let c = RewardConfig { w_dist: 2.0, w_velo: 3.0, w_land: 0.5, ..cfg() };
        let r = RewardState::default().step(&c, 0.6, 1.0, Terminal::Failed);
        // w_dist * (-1) + w_velo * (-1) + w_land * (-200)
        assert!(close(r.total, -2.0 - 3.0 + 0.5 * -200.0));
    }

    #[test]
    fn step_cost_is_subtracted_from_every_step_and_makes_hovering_centred_worthless() {
        let paper = cfg();
        let costed = RewardConfig { step_cost: 2.0, ..cfg() };
        let (mut a, mut b) = (RewardState::default(), RewardState::default());
        for _ in 0..10 {
            let (ra, rb) =
                (a.step(&paper, 0.0, 0.0, Terminal::No), b.step(&costed, 0.0, 0.0, Terminal::No));
            assert!(close(rb.total, ra.total - 2.0));
            // the largest per-step shaping of eq. 7-8 (centred, matched speed, n capped)
            assert!(ra.total <= 5.0 * 0.25 + 0.5 * 5.0 * 0.3 + 1e-6);
            assert!(rb.total <= 1e-6, "hovering centred must not pay with the cost: {}", rb.total);
        }
        let land = b.step(&costed, 0.0, 0.0, Terminal::Landed);
        assert!(close(land.total, a.step(&paper, 0.0, 0.0, Terminal::Landed).total - 2.0));
        assert!(RewardConfig { step_cost: -1.0, ..cfg() }.validate().is_err());
    }

    #[test]
    fn warning_indicator() {
        let c = cfg();
        assert_eq!(c.warning_indicator(0.1), 0.0);
        assert_eq!(c.warning_indicator(c.d_in_m), 0.0);
        assert_eq!(c.warning_indicator(0.3), -1.0);
    }
}
