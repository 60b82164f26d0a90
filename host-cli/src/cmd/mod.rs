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

/// Refuses, before anything runs, an output that names an input or another output
/// (`--json`, when given, names standard output). `None`s are options not given; a
/// `--model` of `default` names no file.
pub(crate) fn check_paths(
    inputs: &[(&str, Option<&std::path::Path>)],
    outputs: &[(&str, Option<&std::path::Path>)],
    json: bool,
) -> anyhow::Result<()> {
    fn some<'a>(
        v: &[(&'a str, Option<&'a std::path::Path>)],
    ) -> Vec<(&'a str, &'a std::path::Path)> {
        v.iter()
            .filter_map(|(n, p)| p.map(|p| (*n, p)))
            .filter(|(n, p)| !(*n == "--model" && p.as_os_str() == "default"))
            .collect()
    }
    let mut outs = some(outputs);
    if json {
        outs.push(("--json", std::path::Path::new("-")));
    }
    myostim_host::io::check_outputs(&some(inputs), &outs)?;
    Ok(())
}

/// Whether any of these outputs is standard output (`-`): the human summary is then
/// left out, as with `--quiet`, so that standard output holds the output alone.
pub(crate) fn to_stdout(outputs: &[Option<&std::path::Path>]) -> bool {
    outputs.iter().flatten().any(|p| p.as_os_str() == "-")
}
