//! Study reports for Landing Lab.
//!
//! A *study* is a matrix of training runs: algorithm x scenario x config variant x
//! seed. Each finished run's policy is tested with the paper's protocol, giving a
//! [`landing_sim::evaluate::EvalReport`]. This crate turns the cells' training
//! curves and test reports into one [`StudyReport`] (JSON-serialisable), with the
//! paper's Tables III to V aggregated over seeds, learning curves, tests of the
//! paper's claimed ordering (LCS > TD3+ACOACH > TD3) with bootstrap CIs, sweep
//! rankings, and renderings as Markdown and as a self-contained HTML page. It
//! knows nothing of HTTP or SQL: the server gathers the cells and calls
//! [`build_report`].

pub mod html;
pub mod markdown;
pub mod paper;
pub mod report;
pub mod stats;
mod svg;
mod tables;
mod text;

pub use report::{build_report, CellResult, ReportOptions, StudyReport};

#[cfg(test)]
pub(crate) mod fixtures;
