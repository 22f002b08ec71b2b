//! `landing-lab bench learn`: TD3 update throughput on one thread, next to the ceiling
//! that the update's matrix products set (`bench_roofline`), and the wall time of a full
//! training run. Printed, never asserted.

use std::time::Instant;

use landing_learn::{
    default_advisor, Algo, NoAdvisor, ObservationMode, Scenario, TrainConfig, Trainer,
};

/// Blocks the timed updates are split into: the figure is their median, as the JAX
/// reference reports the median of its runs (this machine is shared; a block that meets a
/// busy neighbour does not make the figure).
const BLOCKS: u32 = 5;

/// The timed learner: TD3 with Table I's networks at `batch`, updating only when told.
fn bench_config(batch: usize) -> TrainConfig {
    let mut cfg = TrainConfig {
        algo: Algo::Td3,
        scenario: Scenario::B,
        episodes: 1000,
        seed: 1,
        observation: ObservationMode::Paper, // exactly Table I's networks
        ..TrainConfig::default()
    };
    cfg.td3.batch_size = batch;
    cfg.td3.updates_per_episode = 0;
    cfg.td3.updates_per_step = 0.0;
    cfg.td3.random_episodes = 1000;
    cfg
}

/// Updates per second of full TD3 updates (batch sampling and construction
/// included) under `cfg`, after filling B with random-policy episodes: the median over
/// [`BLOCKS`] blocks, and the slowest and fastest block.
fn updates_per_s(cfg: TrainConfig, updates: u32) -> anyhow::Result<(f64, f64, f64)> {
    let mut t = Trainer::new(cfg, Box::new(NoAdvisor))?;
    while t.buffer_len() < 2000 {
        t.run_episode();
    }
    for _ in 0..20 {
        t.one_update(); // warm-up
    }
    let per_block = (updates / BLOCKS).max(1);
    let mut rates: Vec<f64> = (0..BLOCKS)
        .map(|_| {
            let start = Instant::now();
            for _ in 0..per_block {
                t.one_update();
            }
            per_block as f64 / start.elapsed().as_secs_f64()
        })
        .collect();
    rates.sort_by(f64::total_cmp);
    Ok((rates[rates.len() / 2], rates[0], rates[rates.len() - 1]))
}

/// The JAX TD3 reference of `shared/bench` (fused2 mode, one core of this machine), updates/s.
const JAX_FUSED2_UPDATES_PER_S: [(usize, f64); 3] = [(16, 1790.0), (32, 1340.0), (256, 460.0)];

pub fn run(updates: u32, episodes: usize, batch_sizes: &[u32]) -> anyhow::Result<()> {
    if cfg!(debug_assertions) {
        eprintln!("warning: debug build; run `cargo run --release -p landing-lab -- bench learn` for real figures");
    }
    println!("landing-lab bench learn: TD3 updates (critics 9-200-150-1 x2, actor 6-150-75-3 every 2nd update, Adam, soft targets), one thread, burn flex; median of {BLOCKS} blocks");
    let peak_gflops = crate::bench_roofline::print_peak();
    for &batch in batch_sizes {
        let batch = batch as usize;
        let cfg = bench_config(batch);
        let alone = crate::bench_roofline::products_alone(&cfg);
        let (r, slowest, fastest) = updates_per_s(cfg, updates)?;
        let spread = format!("blocks {slowest:.0}-{fastest:.0}");
        match JAX_FUSED2_UPDATES_PER_S.iter().find(|(b, _)| *b == batch) {
            Some((_, jax)) => {
                println!("  batch {batch:>3}: {r:>7.0} updates/s  ({spread}; JAX fused2 reference {jax:.0}; aim {:.0}; ratio {:.2})", 1.5 * jax, r / jax)
            }
            None => println!("  batch {batch:>3}: {r:>7.0} updates/s  ({spread}; no JAX reference at this batch)"),
        }
        let gflops = |per_s: f64| alone.flop * per_s / 1e9;
        println!(
            "             products alone {:.3} ms of {:.1} MFLOP ({:.0} GFLOP/s): at most {:.0} updates/s; measured {:.0} GFLOP/s, {:.0} % of peak, {:.0} % of that ceiling",
            alone.seconds * 1e3,
            alone.flop / 1e6,
            gflops(1.0 / alone.seconds),
            1.0 / alone.seconds,
            gflops(r),
            100.0 * gflops(r) / peak_gflops,
            100.0 * r * alone.seconds,
        );
    }
    if episodes > 0 {
        let cfg = TrainConfig {
            algo: Algo::Lcs,
            scenario: Scenario::B,
            episodes,
            seed: 0,
            ..TrainConfig::default()
        };
        let mut t = Trainer::new(cfg.clone(), default_advisor(&cfg))?;
        t.time_phases();
        let start = Instant::now();
        let mut steps = 0u64;
        let mut successes = 0;
        while !t.is_finished() {
            let m = t.run_episode();
            steps += m.steps as u64;
            successes += m.success as u32;
        }
        let s = start.elapsed().as_secs_f64();
        println!(
            "  full run: lcs, scenario B, {episodes} episodes, seed 0: {s:.1} s wall ({steps} env steps, {} updates, {successes} training successes)",
            t.updates_done()
        );
        if let Some(p) = t.phase_times() {
            let share = |x: f64| 100.0 * x / s;
            let rest = (s - p.episodes_s - p.updates_s - p.validation_s).max(0.0);
            println!(
                "    split: training episodes {:.1} s ({:.0} %, {:.1} us per env step), updates {:.1} s ({:.0} %, {:.0} per s), validation {:.1} s ({:.0} %), the rest {:.1} s (no storage: a server run adds its store's time, `bench study`)",
                p.episodes_s,
                share(p.episodes_s),
                1e6 * p.episodes_s / steps.max(1) as f64,
                p.updates_s,
                share(p.updates_s),
                t.updates_done() as f64 / p.updates_s.max(1e-9),
                p.validation_s,
                share(p.validation_s),
                rest,
            );
        }
    }
    Ok(())
}
