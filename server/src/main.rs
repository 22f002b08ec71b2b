//! `landing-lab`: a thin shell over the libraries. Parsing produces the
//! argument structs of [`cli`]; each subcommand module validates them and calls
//! into `landing-sim`, `landing-learn` and `landing-db`.

mod api;
mod app;
mod bench;
mod bench_api;
mod bench_learn;
mod bench_roofline;
mod bench_store;
mod bench_study;
mod bench_vision;
mod cli;
mod evaluate_cmd;
mod ids;
mod jobs;
mod listen;
mod policy_test;
mod serde_message;
mod serve;
mod studies;
mod study_cmd;
mod token;
mod train_cmd;
mod user_config;
mod vision_cmd;
mod worker;

use clap::Parser;

/// Training allocates and frees many mid-sized tensors per update; mimalloc
/// serves them from thread-local pages instead of glibc's arenas and page faults.
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn main() -> std::process::ExitCode {
    let args = cli::Cli::parse();
    let result = match args.command {
        cli::Command::Serve(a) => serve::run(a),
        cli::Command::Evaluate(a) => evaluate_cmd::run(a),
        cli::Command::Bench(a) => bench::run(a),
        cli::Command::Train(a) => train_cmd::run(a),
        cli::Command::Vision(a) => vision_cmd::run(a),
        cli::Command::Study(a) => study_cmd::run(a),
        cli::Command::Worker(a) => worker::run(a),
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::from(2)
        }
    }
}
