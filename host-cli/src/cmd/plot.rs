//! `myostim plot`.

use anyhow::{Context, Result};
use myostim_host::plot::PlotInput;

use crate::cli::PlotArgs;

pub fn run(args: &PlotArgs, quiet: bool) -> Result<()> {
    let input = PlotInput::load(&args.input)?;
    let title = args.title.clone().unwrap_or_else(|| {
        args.input
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default()
    });
    let figure = input.figure(&title);
    figure.save(&args.out)?;
    if args.json {
        let v = serde_json::json!({
            "input": args.input.display().to_string(),
            "kind": input.kind(),
            "out": args.out.display().to_string(),
            "panels": figure.panels.iter().map(|p| serde_json::json!({
                "y_label": p.y_label,
                "series": p.series.iter().map(|s| s.label.clone()).collect::<Vec<_>>(),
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
            args.input.display(),
            args.out.display()
        );
    }
    Ok(())
}
