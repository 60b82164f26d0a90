//! One file per subcommand.

mod limits;
mod model;
mod pattern;
mod simulate;
mod synthesize;

use crate::cli::{Cli, Command};

/// Runs the chosen subcommand.
pub fn run(cli: &Cli) -> anyhow::Result<()> {
    match &cli.command {
        Command::Model(m) => model::run(m),
        Command::Simulate(args) => simulate::run(args, cli.quiet),
        Command::Pattern(p) => pattern::run(p, cli.quiet),
        Command::Limits(l) => limits::run(l),
        Command::Synthesize(args) => synthesize::run(args, cli.quiet),
        Command::SynthesisTable { reports } => synthesize::table(reports),
    }
}
