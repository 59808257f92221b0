//! Command-line tools: offline processing, benchmarks and tuning studies.
pub mod args;
pub mod bench_broad;
pub mod bench_sim;
pub mod replay;
pub mod simulate;
pub mod stats;
pub mod tune;
