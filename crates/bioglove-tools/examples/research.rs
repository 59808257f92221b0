//! The research benchmarks without the server: `cargo run --release -p bioglove-tools --example
//! research -- broad --data DIR [--rate 22]` or `… -- sim [--condition C]` take the same
//! arguments as `bioglove bench broad` and `bioglove bench sim`; `… -- startup` runs
//! [`bioglove_tools::bench_startup`]. They build in a fraction of the
//! time (the server's crates are not compiled), which matters when iterating on a filter.

use clap::{Parser, Subcommand};

#[derive(Parser)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// As `bioglove bench broad`.
    Broad(bioglove_tools::bench_broad::BenchBroadArgs),
    /// As `bioglove bench sim`.
    Sim(bioglove_tools::bench_sim::BenchSimArgs),
    /// The start-up benchmark (a disturbed field from the first sample).
    Startup(bioglove_tools::bench_startup::BenchStartupArgs),
}

fn main() -> anyhow::Result<()> {
    match Cli::parse().command {
        Command::Broad(args) => bioglove_tools::bench_broad::run(&args),
        Command::Sim(args) => bioglove_tools::bench_sim::run(&args),
        Command::Startup(args) => bioglove_tools::bench_startup::run(&args),
    }
}
