//! One file per subcommand.

mod coactuate;
mod device;
mod identify;
mod invert;
mod limits;
mod model;
mod muscle;
mod pattern;
mod plot;
mod record;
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
        Command::Muscle(m) => muscle::run(m, cli.quiet),
        Command::Invert(args) => invert::run(args, cli.quiet),
        Command::Identify(i) => identify::run(i, cli.quiet),
        Command::Record(r) => record::run(r, cli.quiet),
        Command::Plot(args) => plot::run(args, cli.quiet),
        Command::Synthesize(args) => synthesize::run(args, cli.quiet),
        Command::SynthesisTable { reports } => synthesize::table(reports),
        Command::Coactuate(args) => coactuate::run(args, cli.quiet),
        Command::Device(d) => device::run(d, cli.quiet),
    }
}
