//! Crate-level tests: resume equivalence, checkpoints, advice plumbing. Tiny
//! networks and short episodes keep them fast; the real experiments live in the CLI.

use landing_sim::evaluate::{run_episode, Controller};
use landing_sim::{LandingEnv, Observation, SimConfig};

use super::*;

pub(crate) fn tiny(algo: Algo) -> TrainConfig {
    let mut cfg = TrainConfig { algo, episodes: 4, seed: 11, ..TrainConfig::default() };
    cfg.sim = Some(SimConfig { time_limit_s: 2.0, ..SimConfig::scenario_b() });
    cfg.td3.actor_hidden = [16, 8];
    cfg.td3.critic_hidden = [16, 8];
    cfg.td3.batch_size = 8;
    cfg.td3.min_buffer = 16;
    cfg.td3.updates_per_episode = 6;
    cfg.td3.updates_per_step = 0.0;
    cfg.acoach.advised_episodes = 2;
    cfg
}

fn assert_send<T: Send>() {}

#[test]
fn trainer_is_send() {
    assert_send::<Trainer>();
    assert_send::<PolicyController>();
}

#[test]
fn resumed_run_matches_uninterrupted_run() {
    for algo in [Algo::Lcs, Algo::Td3] {
        let cfg = tiny(algo);
        let mut straight = Trainer::new(cfg.clone(), default_advisor(&cfg)).unwrap();
        let all: Vec<EpisodeMetrics> = (0..4).map(|_| straight.run_episode()).collect();
        assert!(all.iter().any(|m| m.updates > 0), "{all:?}");
        if algo == Algo::Lcs {
            assert!(all[0].advised_steps > 0 && all[3].advised_steps == 0, "{all:?}");
        }

        let mut first = Trainer::new(cfg.clone(), default_advisor(&cfg)).unwrap();
        let mut resumed_metrics: Vec<EpisodeMetrics> =
            (0..2).map(|_| first.run_episode()).collect();
        let bytes = first.save_state();
        drop(first);
        let mut resumed = Trainer::resume(cfg.clone(), default_advisor(&cfg), &bytes).unwrap();
        assert_eq!(resumed.episodes_done(), 2);
        resumed_metrics.extend((0..2).map(|_| resumed.run_episode()));
        assert_eq!(all, resumed_metrics, "{algo:?}");
        // Same weights (the bytes differ only in burn's random parameter ids).
        let mut a = PolicyController::from_checkpoint(&straight.policy_checkpoint()).unwrap();
        let mut b = PolicyController::from_checkpoint(&resumed.policy_checkpoint()).unwrap();
        for k in 0..5 {
            let obs = Observation {
                values: [0.3 * k as f32, -0.2, 2.0, 0.1, 0.0, -1.0],
                ..Default::default()
            };
            assert_eq!(a.act(&obs), b.act(&obs));
        }
    }
}

#[test]
fn every_training_episode_replays_from_its_seed_and_actions() {
    let cfg = tiny(Algo::Lcs);
    let mut trainer = Trainer::new(cfg.clone(), default_advisor(&cfg)).unwrap();
    for _ in 0..3 {
        let m = trainer.run_episode();
        assert_eq!(m.actions_mps.len() as u32, m.steps);
        let r = landing_sim::replay::replay_verified(
            &cfg.sim_config(),
            m.seed,
            &m.actions_mps,
            m.final_state_hash,
        )
        .unwrap_or_else(|e| panic!("episode {}: {e}", m.episode_idx));
        assert_eq!(r.outcome, Some(m.outcome));
        // Not in metrics.jsonl: the line stays one small record.
        assert!(!serde_json::to_string(&m).unwrap().contains("actions_mps"));
    }
}

#[test]
fn resume_rejects_other_configs_and_corrupt_states() {
    let cfg = tiny(Algo::Mctd3);
    let mut t = Trainer::new(cfg.clone(), Box::new(NoAdvisor)).unwrap();
    t.run_episode();
    let bytes = t.save_state();
    let other = TrainConfig { seed: 12, ..cfg.clone() };
    assert!(matches!(
        Trainer::resume(other, Box::new(NoAdvisor), &bytes),
        Err(LearnError::State(_))
    ));
    assert!(Trainer::resume(cfg.clone(), Box::new(NoAdvisor), &bytes[..bytes.len() / 2]).is_err());
    assert!(Trainer::resume(cfg.clone(), Box::new(NoAdvisor), b"garbage").is_err());
    // more episodes is allowed
    let longer = TrainConfig { episodes: 10, ..cfg };
    assert!(Trainer::resume(longer, Box::new(NoAdvisor), &bytes).is_ok());
}

#[test]
fn policy_checkpoint_round_trips_and_bad_ones_are_errors() {
    let cfg = tiny(Algo::Td3);
    let mut t = Trainer::new(cfg.clone(), Box::new(NoAdvisor)).unwrap();
    t.run_episode();
    let bytes = t.policy_checkpoint();
    let mut p = PolicyController::from_checkpoint(&bytes).unwrap();
    assert_eq!(p.header().net.actor_hidden, [16, 8]);
    let mut env =
        LandingEnv::new(SimConfig { time_limit_s: 2.0, ..SimConfig::test_speed(0.5) }).unwrap();
    let ep = run_episode(&mut env, &mut p, 5, false);
    assert!(ep.steps > 0);
    p.reset();
    let a = p.act(&Observation { values: [0.5, 0.0, 2.0, 0.0, 0.0, -1.0], ..Default::default() });
    assert!(a.vx_mps.abs() <= 2.0 && a.vz_mps.abs() <= 1.0);

    // corrupt: every truncation and some flipped bytes
    for cut in [0, 4, 8, 20, bytes.len() / 2, bytes.len() - 1] {
        assert!(PolicyController::from_checkpoint(&bytes[..cut]).is_err(), "cut at {cut}");
    }
    let mut flipped = bytes.clone();
    let n = flipped.len();
    for b in &mut flipped[n - 200..] {
        *b ^= 0x5a;
    }
    assert!(PolicyController::from_checkpoint(&flipped).is_err());
    // weights of a 16-8 actor under a header that claims Table I's 150-75
    let header = String::from_utf8_lossy(&bytes).contains("[16,8]");
    assert!(header);
    let wrong = crate::state::write_container(
        b"LLPOLCY1",
        &[
            ("header", br#"{"format_version":1,"net":{"observation":"previous_action","actor_hidden":[150,75]},"action_scale":{"max_mps":[2.0,2.0,1.0]},"algo":"td3","seed":0,"episodes":1}"#),
            ("actor", &t.learner_actor_bytes()),
        ],
    );
    match PolicyController::from_checkpoint(&wrong) {
        Err(LearnError::Checkpoint(msg)) => assert!(msg.contains("do not fit"), "{msg}"),
        Err(e) => panic!("wrong error kind: {e}"),
        Ok(_) => panic!("a checkpoint for other network sizes loaded"),
    }
}

#[test]
fn channel_advice_replaces_actions_and_ingest_feeds_acoach() {
    let cfg = tiny(Algo::Lcs);
    let (advisor, tx) = ChannelAdvisor::channel();
    let mut t = Trainer::new(cfg.clone(), Box::new(advisor)).unwrap();
    for _ in 0..5 {
        tx.send(landing_sim::Action::new(0.5, 0.0, -0.5)).unwrap();
    }
    let m = t.run_episode();
    assert_eq!(m.advised_steps, 1, "queued messages collapse into one piece of advice");
    let before = t.buffer_len();
    let tr = Transition {
        obs: [0.3, 0.1, 2.0, 0.0, 0.0, -1.0],
        action: [0.2, 0.0, -0.5],
        reward: -1.0,
        next_obs: [0.28, 0.1, 1.95, 0.0, 0.0, -1.0],
        done: true,
        advised: true,
        ..Default::default()
    };
    let bad = Transition { reward: f32::NAN, ..tr };
    assert_eq!(t.ingest_advised_transitions(&[tr, tr, bad]), 2);
    assert_eq!(t.buffer_len(), before + 2);
    assert!(t.mandatory_len() >= 10);
}

#[test]
fn the_discriminator_weight_anneals_linearly_to_its_final_weight() {
    let mut m = Mctd3Config {
        discriminator_weight: 2.0,
        discriminator_anneal_episodes: 0,
        discriminator_final_weight: 0.0,
        ..Mctd3Config::default()
    };
    assert_eq!(m.discriminator_weight_at(7), 2.0, "constant without annealing");
    m.discriminator_anneal_episodes = 4;
    let w: Vec<f64> = (0..6).map(|e| m.discriminator_weight_at(e)).collect();
    assert_eq!(w, [2.0, 1.5, 1.0, 0.5, 0.0, 0.0]);
    m.discriminator_final_weight = 0.4;
    let w: Vec<f64> = (0..6).map(|e| m.discriminator_weight_at(e)).collect();
    assert!(
        w.iter().zip([2.0, 1.6, 1.2, 0.8, 0.4, 0.4]).all(|(a, b)| (a - b).abs() < 1e-12),
        "{w:?}"
    );
    m.discriminator_anneal_episodes = 0;
    assert_eq!(m.discriminator_weight_at(100), 2.0);
}

#[test]
fn validation_keeps_the_best_policy_across_a_resume() {
    let mut cfg = tiny(Algo::Lcs);
    cfg.validation = ValidationConfig {
        every_episodes: 1,
        trials_per_speed: 2,
        speeds_mps: vec![0.0, 0.5],
        ..ValidationConfig::default()
    };
    let mut t = Trainer::new(cfg.clone(), default_advisor(&cfg)).unwrap();
    let first: Vec<EpisodeMetrics> = (0..2).map(|_| t.run_episode()).collect();
    assert!(first.iter().all(|m| m.validation_success_rate.is_some()));
    let best = t.best_policy().unwrap().clone();
    assert!(best.episodes == 1 || best.episodes == 2);
    let rates: Vec<f64> = first.iter().map(|m| m.validation_success_rate.unwrap()).collect();
    assert_eq!(best.mean_success_rate, rates.iter().cloned().fold(f64::MIN, f64::max));
    assert_eq!(
        first[best.episodes - 1].validation_landing_distance_m,
        best.mean_landing_distance_m,
        "the episode's metrics carry its validation's distance"
    );
    PolicyController::from_checkpoint(&best.checkpoint).unwrap();
    let resumed = Trainer::resume(cfg.clone(), default_advisor(&cfg), &t.save_state()).unwrap();
    assert_eq!(resumed.best_policy(), Some(&best));
    assert_eq!(resumed.best_policy().unwrap().checkpoint, best.checkpoint);
    // Off: no validation, no best.
    cfg.validation.every_episodes = 0;
    let mut off = Trainer::new(cfg.clone(), default_advisor(&cfg)).unwrap();
    let m = off.run_episode();
    assert!(m.validation_success_rate.is_none() && m.validation_landing_distance_m.is_none());
    assert!(off.best_policy().is_none());
}

#[test]
fn the_discriminator_modes_and_the_huber_loss_change_the_update() {
    use rand::SeedableRng;
    let mut base = tiny(Algo::Mctd3);
    base.td3.actor_lr = 1e-2;
    base.mctd3.critic_huber_delta = None; // eq. 4's squared error
                                          // Half the transitions reward +50, half -50: TD errors of both signs on a fresh critic.
    let mut batch = agent::Batch::with_capacity(8, base.observation.input_dim());
    for i in 0..8 {
        let k = i as f32;
        let t = Transition {
            obs: [0.1 * k, -0.2, 1.0 + 0.1 * k, 0.0, 0.3, -0.5],
            action: [0.5, -0.5, 0.2 * k - 0.7],
            reward: if i % 2 == 0 { 50.0 } else { -50.0 },
            next_obs: [0.1 * k, -0.1, 0.9 + 0.1 * k, 0.0, 0.3, -0.5],
            ..Transition::default()
        };
        batch.push(&base, &t, 1.0);
    }
    batch.target_noise = vec![0.0; 8 * 3];
    // Two updates (the second moves the actor): the critic loss of each, and the actor's action.
    let update = |cfg: &TrainConfig, weight: f64| {
        let mut learner = agent::Learner::new(cfg, &mut rand_chacha::ChaCha8Rng::seed_from_u64(5));
        let losses: Vec<f32> = (0..2).map(|_| learner.update(&batch, weight).critic_loss).collect();
        (losses, learner.act(&batch.s[..cfg.observation.input_dim()]))
    };
    let (plain_losses, plain) = update(&base, 0.0);
    let (_, pulled) = update(&base, 2.0);
    let mut weighted_cfg = base.clone();
    weighted_cfg.mctd3.discriminator_mode = DiscriminatorMode::Weight;
    let (_, weighted) = update(&weighted_cfg, 2.0);
    assert!(
        plain != pulled && plain != weighted && pulled != weighted,
        "{plain:?} {pulled:?} {weighted:?}"
    );
    let mut huber = base.clone();
    huber.mctd3.critic_huber_delta = Some(0.05);
    let (huber_losses, _) = update(&huber, 0.0);
    assert!(
        huber_losses[0] < plain_losses[0] && huber_losses[0] > 0.0,
        "{huber_losses:?} vs {plain_losses:?}"
    );
    let mut td3 = huber.clone();
    td3.algo = Algo::Td3;
    assert_eq!(
        update(&td3, 0.0).0,
        plain_losses,
        "the Huber loss comes with PER, not with plain TD3"
    );

    huber.mctd3.critic_huber_delta = Some(0.0);
    assert_eq!(huber.validate().unwrap_err().field, "mctd3.critic_huber_delta");
    let json = r#"{"mctd3":{"discriminator_mode":"weight","critic_huber_delta":1.5}}"#;
    let parsed: TrainConfig = serde_json::from_str(json).unwrap();
    assert_eq!(
        (parsed.mctd3.discriminator_mode, parsed.mctd3.critic_huber_delta),
        (DiscriminatorMode::Weight, Some(1.5))
    );
}

#[test]
fn the_huber_loss_is_squared_inside_its_threshold_and_linear_outside() {
    use burn::tensor::{Device, Tensor, TensorData};
    let e = Tensor::<2>::from_data(
        TensorData::new(vec![-3.0f32, -0.5, 0.0, 0.5, 2.0], [5, 1]),
        &Device::flex(),
    );
    let v = crate::agent::to_vec(crate::agent::huber(e, 1.0));
    assert_eq!(v, vec![5.0, 0.25, 0.0, 0.25, 3.0]);
}

#[test]
fn the_platform_frame_adds_the_lp_velocity_and_clips_to_the_limits() {
    use crate::nets::ActionScale;
    let limits =
        landing_sim::config::ActionLimits { max_horizontal_mps: 2.0, max_vertical_mps: 1.0 };
    let obs = Observation { values: [0.1, 0.0, 2.0, 0.0, 0.0, 0.0], lp_velocity_mps: [0.8, -0.3] };
    let world = ActionScale::new(&limits, ActionFrame::World);
    let platform = ActionScale::new(&limits, ActionFrame::Platform);
    let close = |a: [f32; 3], b: [f32; 3]| (0..3).all(|i| (a[i] - b[i]).abs() < 1e-6);
    let v = |a: landing_sim::Action| [a.vx_mps, a.vy_mps, a.vz_mps];
    assert_eq!(v(world.to_action([0.5, -0.25, 0.5], &obs)), [1.0, -0.5, 0.5]);
    assert!(close(v(platform.to_action([0.5, -0.25, 0.5], &obs)), [1.8, -0.8, 0.5]));
    // 0.9 * 2 + 0.8 = 2.6 m/s is clipped to 2 as the simulator clips it; the next step sees
    // what was flown, relative to the LP: (2 - 0.8) / 2.
    assert_eq!(platform.to_action([0.9, 0.0, 0.0], &obs).vx_mps, 2.0);
    assert!(close(platform.executed_normalised([0.9, 0.0, 0.0], &obs), [0.6, 0.0, 0.0]));
    assert_eq!(world.executed_normalised([0.9, 0.0, 0.0], &obs), [0.9, 0.0, 0.0]);
    let command = landing_sim::Action::new(1.8, -0.8, 0.5);
    assert!(close(platform.to_normalised(&command, &obs), [0.5, -0.25, 0.5]));
    assert_eq!(
        platform.delta_to_normalised([0.4, 0.0, -2.0]),
        [0.2, 0.0, -1.0],
        "a correction is not offset"
    );

    // End to end: a run in the platform frame writes a checkpoint whose controller adds the
    // LP's velocity; checkpoints written before the option existed read as the world frame.
    let cfg = TrainConfig { action_frame: ActionFrame::Platform, ..tiny(Algo::Td3) };
    let mut t = Trainer::new(cfg.clone(), Box::new(NoAdvisor)).unwrap();
    t.run_episode();
    let mut p = PolicyController::from_checkpoint(&t.policy_checkpoint()).unwrap();
    assert_eq!(p.header().action_scale.frame, ActionFrame::Platform);
    let still = Observation { lp_velocity_mps: [0.0, 0.0], ..obs };
    let (a_moving, a_still) = (p.act(&obs), {
        p.reset();
        p.act(&still)
    });
    assert!(
        (a_moving.vx_mps - a_still.vx_mps - 0.8).abs() < 1e-6 || a_moving.vx_mps == 2.0,
        "{a_moving:?} {a_still:?}"
    );
    assert!((a_moving.vy_mps - a_still.vy_mps + 0.3).abs() < 1e-6, "{a_moving:?} {a_still:?}");
    let old: ActionScale = serde_json::from_str(r#"{"max_mps":[2.0,2.0,1.0]}"#).unwrap();
    assert_eq!(old.frame, ActionFrame::World);
    // The default is the platform frame; a stored config of version 1 (no field) trained in
    // the world frame; a user's config without the field gets the default.
    assert_eq!(TrainConfig::default().action_frame, ActionFrame::Platform);
    let v1 = serde_json::json!({});
    assert_eq!(TrainConfig::from_stored(v1).unwrap().action_frame, ActionFrame::World);
    for (json, want) in
        [("{}", ActionFrame::Platform), (r#"{"action_frame":"world"}"#, ActionFrame::World)]
    {
        assert_eq!(serde_json::from_str::<TrainConfig>(json).unwrap().action_frame, want, "{json}");
    }
    assert!(serde_json::from_str::<TrainConfig>(r#"{"action_frame":"body"}"#).is_err());
}

#[test]
fn mirrored_batches_change_the_updates_and_stay_reproducible() {
    let run_algo = |algo: Algo, p: f64| {
        let mut cfg = tiny(algo);
        cfg.mctd3.mirror_probability = p;
        let mut t = Trainer::new(cfg, Box::new(NoAdvisor)).unwrap();
        let episodes: Vec<_> = (0..4).map(|_| t.run_episode()).collect();
        episodes.into_iter().map(|m| (m.mean_critic_loss, m.actions_mps)).collect::<Vec<_>>()
    };
    let run = |p: f64| run_algo(Algo::Mctd3, p);
    let (plain, mirrored) = (run(0.0), run(0.5));
    assert!(plain.iter().any(|(loss, _)| loss.is_some()), "the tiny run must update");
    assert_ne!(plain, mirrored, "reflected transitions must reach the update");
    assert_eq!(mirrored, run(0.5), "same seed, same run");
    assert_eq!(
        run_algo(Algo::Td3Acoach, 0.0),
        run_algo(Algo::Td3Acoach, 0.5),
        "MCTD3's only: td3-acoach does not reflect"
    );
    let mut cfg = TrainConfig::default();
    cfg.mctd3.mirror_probability = 1.5;
    assert_eq!(cfg.validate().unwrap_err().field, "mctd3.mirror_probability");
    // A stored mctd3 object of version 1 (no field) trained without reflection; a user's
    // config gets the default, inside an mctd3 object of its own too.
    assert_eq!(TrainConfig::default().mctd3.mirror_probability, 0.5);
    let stored = r#"{"mctd3":{"bv_copies":3}}"#;
    let v1 = TrainConfig::from_stored(serde_json::from_str(stored).unwrap()).unwrap();
    assert_eq!(v1.mctd3.mirror_probability, 0.0);
    for (json, want) in
        [("{}", 0.5), (stored, 0.5), (r#"{"mctd3":{"mirror_probability":0.0}}"#, 0.0)]
    {
        let cfg = serde_json::from_str::<TrainConfig>(json).unwrap();
        assert_eq!(
            (cfg.mctd3.mirror_probability, cfg.mctd3.bv_copies == 3),
            (want, json == stored),
            "{json}"
        );
    }
}
