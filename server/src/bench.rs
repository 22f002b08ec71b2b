//! `landing-lab bench`: throughput figures, printed, never asserted.

use std::time::Instant;

use landing_sim::quadrotor::Wrench;
use landing_sim::rapier3d::math::Vector;
use landing_sim::world::SimWorld;
use landing_sim::{LandingEnv, PdLander, SimConfig};

use crate::cli::{BenchArgs, BenchWhat};

pub fn run(args: BenchArgs) -> anyhow::Result<()> {
    match args.what {
        BenchWhat::Sim { steps } => bench_sim(steps.max(1000)),
        BenchWhat::Learn { updates, episodes, batch_sizes } => {
            crate::bench_learn::run(updates.max(10), episodes, &batch_sizes)
        }
        BenchWhat::Api { rate, seconds, web_dir, database, workers } => {
            crate::bench_api::run(rate, seconds, &web_dir, database.as_ref(), workers)
        }
        BenchWhat::Store { databases, episodes, rounds } => {
            crate::bench_store::run(databases, episodes, rounds)
        }
        BenchWhat::Vision { frames } => crate::bench_vision::run(frames),
        BenchWhat::Study {
            algos,
            scenarios,
            seeds,
            episodes,
            trials,
            max_jobs,
            workers,
            pin,
            database,
        } => {
            let req = serde_json::json!({
                "name": "bench", "algos": algos, "scenarios": scenarios, "seeds": seeds,
                "episodes": episodes, "tests": {"trials": trials},
            });
            let runner = match (workers, database) {
                (Some(n), Some(url)) => crate::bench_study::Runner::Workers { n, pin, url },
                _ => crate::bench_study::Runner::InProcess { max_jobs },
            };
            crate::bench_study::run(req, runner)
        }
    }
}

struct SimFigures {
    control_steps_per_s: f64,
    substeps: u32,
    env_step_us: f64,
    rapier_step_us: f64,
}

fn measure(cfg: &SimConfig, control_steps: u32) -> anyhow::Result<SimFigures> {
    let mut env = LandingEnv::new(cfg.clone())?;
    let mut pd = PdLander::new(landing_sim::baseline::PdConfig {
        dt_s: env.control_dt_s(),
        ..Default::default()
    });
    let start = Instant::now();
    landing_sim::evaluate::fly_steps(&mut env, &mut pd, control_steps)?;
    let env_s = start.elapsed().as_secs_f64();

    // A bare rapier step of the same world: same bodies and colliders, no controller, no MDP.
    let substeps = cfg.substeps();
    let ugv = landing_sim::trajectory::UgvMotion::new(&cfg.trajectory, 0);
    let start_m = Vector::new(-1.0, 0.0, cfg.ugv.lp_top_z_m() + cfg.start.height_above_lp_m);
    let mut world = SimWorld::new(cfg, ugv.state(), start_m, 0.0);
    // Weight-cancelling force so the UAV floats where it flies in an episode.
    let hover = Wrench {
        force_n: Vector::new(0.0, 0.0, cfg.uav.mass_kg * landing_sim::GRAVITY_MPS2),
        torque_nm: Vector::ZERO,
    };
    let n_bare = control_steps * substeps;
    let start = Instant::now();
    for _ in 0..n_bare {
        world.step(&hover, ugv.state());
    }
    let bare_s = start.elapsed().as_secs_f64();
    Ok(SimFigures {
        control_steps_per_s: control_steps as f64 / env_s,
        substeps,
        env_step_us: 1e6 * env_s / control_steps as f64,
        rapier_step_us: 1e6 * bare_s / n_bare as f64,
    })
}

fn bench_sim(steps: u32) -> anyhow::Result<()> {
    if cfg!(debug_assertions) {
        eprintln!("warning: debug build; run `cargo run --release -p landing-lab -- bench sim` for real figures");
    }
    println!("landing-lab bench sim: {steps} control steps per configuration, one thread, PD baseline flying");
    let default = SimConfig::scenario_b();
    let pybullet_rates =
        SimConfig { physics_hz: 240.0, control_hz: 48.0, ..SimConfig::scenario_b() };
    for (name, cfg) in
        [("default rates", default), ("240 Hz physics / 48 Hz control", pybullet_rates)]
    {
        let f = measure(&cfg, steps)?;
        println!(
            "{name:>32}: {:>9.0} control steps/s | {:>2} physics steps per control step | env step {:>6.2} us = {:>5.2} bare rapier steps ({:.2} us each; {:.2}x per physics step)",
            f.control_steps_per_s,
            f.substeps,
            f.env_step_us,
            f.env_step_us / f.rapier_step_us,
            f.rapier_step_us,
            f.env_step_us / (f.rapier_step_us * f.substeps as f64),
        );
    }
    println!("reference: gym-pybullet-drones velocity env, ~1,300 control steps/s on one core of this machine (aim: 20x = 26,000)");

    // A learned policy flying instead of the PD: the live view's per-step work.
    let cfg = landing_learn::TrainConfig {
        algo: landing_learn::Algo::Td3,
        episodes: 1,
        seed: 0,
        ..Default::default()
    };
    let checkpoint =
        landing_learn::Trainer::new(cfg.clone(), landing_learn::default_advisor(&cfg))?
            .policy_checkpoint();
    let mut policy = landing_learn::PolicyController::from_checkpoint(&checkpoint)?;
    let mut env = LandingEnv::new(SimConfig::default())?;
    let start = Instant::now();
    landing_sim::evaluate::fly_steps(&mut env, &mut policy, steps)?;
    let policy_s = start.elapsed().as_secs_f64();
    println!(
        "{:>32}: {:>9.0} control steps/s (actor {:?} on burn flex, one forward pass per step)",
        "default rates, policy flying",
        steps as f64 / policy_s,
        cfg.td3.actor_hidden
    );
    Ok(())
}
