//! The `bioglove` binary: the command line puts the server library and the research tools
//! (`bioglove-tools`) side by side, so the server itself depends on no research tool.
mod cli;

fn main() -> anyhow::Result<()> {
    cli::run()
}
