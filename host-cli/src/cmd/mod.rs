//! One file per subcommand.

mod model;
mod simulate;

use crate::cli::{Cli, Command};

/// Runs the chosen subcommand.
pub fn run(cli: &Cli) -> anyhow::Result<()> {
    match &cli.command {
        Command::Model(m) => model::run(m),
        Command::Simulate(args) => simulate::run(args, cli.quiet),
    }
}
