//! One file per subcommand.

mod coactuate;
mod invert;
mod limits;
mod model;
mod muscle;
mod pattern;
mod simulate;

use crate::cli::{Cli, Command};

/// Runs the chosen subcommand.
pub fn run(cli: &Cli) -> anyhow::Result<()> {
    match &cli.command {
        Command::Model(m) => model::run(m),
        Command::Simulate(args) => simulate::run(args, cli.quiet),
        Command::Pattern(p) => pattern::run(p, cli.quiet),
        Command::Limits(l) => limits::run(l),
        Command::Muscle(m) => muscle::run(m, cli.quiet),
        Command::Invert(args) => invert::run(args, cli.quiet),
        Command::Coactuate(args) => coactuate::run(args, cli.quiet),
    }
}
