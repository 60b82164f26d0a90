//! `myostim plot`.

use anyhow::{Context, Result};
use myostim_host::plot::{PlotInput, PlotKind};

use crate::cli::{PlotArgs, PlotKindArg};

pub fn run(args: &PlotArgs, quiet: bool) -> Result<()> {
    let inputs: Vec<(&str, Option<&std::path::Path>)> = args
        .inputs
        .iter()
        .map(|p| ("INPUT", Some(p.as_path())))
        .collect();
    crate::cmd::check_paths(&inputs, &[("--out", Some(&args.out))], args.json)?;
    let kind = args.kind.map(|k| match k {
        PlotKindArg::Trajectory => PlotKind::Trajectory,
        PlotKindArg::Pattern => PlotKind::Pattern,
        PlotKindArg::Pulses => PlotKind::Pulses,
        PlotKindArg::Opensim => PlotKind::OpenSim,
        PlotKindArg::Synthesis => PlotKind::Synthesis,
        PlotKindArg::Coactuation => PlotKind::Coactuation,
        PlotKindArg::CoactuationFatigue => PlotKind::CoactuationFatigue,
    });
    let input = PlotInput::load_as(&args.inputs, kind);
    let names: Vec<String> = args
        .inputs
        .iter()
        .map(|p| {
            p.file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_else(|| p.display().to_string())
        })
        .collect();
    let title = args.title.clone().unwrap_or_else(|| names.join(", "));
    let drawn = input.and_then(|input| {
        let figure = input.figure(&title);
        figure.save(&args.out).map(|()| (input, figure))
    });
    let (input, figure) = drawn?;
    let shown: Vec<String> = args
        .inputs
        .iter()
        .map(|p| p.display().to_string())
        .collect();
    if args.json {
        let v = serde_json::json!({
            "input": shown.join(" "),
            "inputs": shown,
            "kind": input.kind(),
            "out": args.out.display().to_string(),
            "panels": figure.panels.iter().map(|p| serde_json::json!({
                "title": p.title,
                "y_label": p.y_label,
                "series": p.series.iter().map(|s| s.label.clone()).collect::<Vec<_>>(),
                "bars": p.bars.as_ref().map(|b| b.groups.iter().map(|g| g.0.clone()).collect::<Vec<_>>()),
                "table_rows": p.table.len(),
            })).collect::<Vec<_>>(),
        });
        println!(
            "{}",
            serde_json::to_string(&v).context("cannot format the summary")?
        );
    } else if !quiet {
        println!(
            "drew {} {} as {}",
            input.kind(),
            shown.join(", "),
            args.out.display()
        );
    }
    Ok(())
}
