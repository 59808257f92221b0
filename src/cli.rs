//! Command line: `bioglove <command>`.
use clap::{Parser, Subcommand};

/// BioGlove: wrist range-of-motion evaluations from a two-IMU glove.
#[derive(Debug, Parser)]
#[command(name = "bioglove", version, about)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Run the web server.
    Serve(crate::admin_cli::ServeArgs),
    /// Manage institutions.
    Institution {
        #[command(subcommand)]
        cmd: crate::admin_cli::InstitutionCommand,
    },
    /// Manage user accounts.
    User {
        #[command(subcommand)]
        cmd: crate::admin_cli::UserCommand,
    },
    /// Benchmarks of the sensing core.
    Bench {
        #[command(subcommand)]
        which: BenchCommand,
    },
    /// The thesis's offline gain study (Madgwick β, Mahony Kp/Ki) on a stream with ground truth.
    Tune(crate::tools::tune::TuneArgs),
    /// Re-process a recorded stream or raw log: wrist angles per loop, evaluation maxima.
    Replay(crate::tools::replay::ReplayArgs),
    /// Run a scenario of the virtual glove: its wire stream to a file, stdout or a live pty.
    Simulate(crate::tools::simulate::SimulateArgs),
}

#[derive(Debug, Subcommand)]
enum BenchCommand {
    /// Orientation filters on BROAD trials, scored with the BROAD error metric.
    Broad(crate::tools::bench_broad::BenchBroadArgs),
    /// Wrist-angle accuracy of both angle methods on the simulator's scenarios.
    Sim(crate::tools::bench_sim::BenchSimArgs),
    /// Evaluation table of the web platform: filter and render one page, p50/p99.
    Table(crate::admin_cli::BenchTableArgs),
    /// REST API: evaluations with raw logs uploaded by concurrent clients, per second and p50/p99.
    Upload(crate::bench::upload::BenchUploadArgs),
}

/// Parses the command line and runs the chosen command.
pub fn run() -> anyhow::Result<()> {
    let cli = Cli::parse();
    match cli.command {
        Command::Serve(args) => crate::admin_cli::serve(args),
        Command::Institution { cmd } => crate::admin_cli::institution(cmd),
        Command::User { cmd } => crate::admin_cli::user(cmd),
        Command::Bench {
            which: BenchCommand::Table(args),
        } => crate::admin_cli::bench_table(args),
        Command::Bench {
            which: BenchCommand::Upload(args),
        } => crate::admin_cli::bench_upload(args),
        Command::Bench {
            which: BenchCommand::Broad(args),
        } => crate::tools::bench_broad::run(&args),
        Command::Bench {
            which: BenchCommand::Sim(args),
        } => crate::tools::bench_sim::run(&args),
        Command::Tune(args) => crate::tools::tune::run(&args),
        Command::Replay(args) => crate::tools::replay::run(&args),
        Command::Simulate(args) => crate::tools::simulate::run(&args),
    }
}
