//! Command-line tools: offline processing, benchmarks and tuning studies.
//!
//! One module per `bioglove` subcommand (its clap `Args` and its `run`), built on `bioglove-core`
//! and `bioglove-sim` only, never on the server; the binary parses the command line and calls them.
pub mod args;
pub mod bench_broad;
pub mod bench_sim;
pub mod bench_startup;
pub mod replay;
pub mod scored_pairs;
pub mod simulate;
pub mod stats;
pub mod tune;
