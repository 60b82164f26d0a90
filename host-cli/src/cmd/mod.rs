//! One file per subcommand.

mod limits;
mod model;
mod pattern;
mod plot;
mod record;
mod simulate;

use crate::cli::{Cli, Command};

/// Runs the chosen subcommand.
pub fn run(cli: &Cli) -> anyhow::Result<()> {
    match &cli.command {
        Command::Model(m) => model::run(m),
        Command::Simulate(args) => simulate::run(args, cli.quiet),
        Command::Pattern(p) => pattern::run(p, cli.quiet),
        Command::Limits(l) => limits::run(l),
        Command::Record(r) => record::run(r, cli.quiet),
        Command::Plot(args) => plot::run(args, cli.quiet),
    }
}
