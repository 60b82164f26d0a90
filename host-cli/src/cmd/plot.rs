//! `myostim plot`.

use anyhow::{Context, Result};
use myostim_host::plot::PlotInput;

use crate::cli::PlotArgs;

pub fn run(args: &PlotArgs, quiet: bool) -> Result<()> {
    let progress = crate::progress::Progress::start("drawing", quiet);
    let input = PlotInput::load(&args.input)?;
    let title = args.title.clone().unwrap_or_else(|| {
        args.input
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default()
    });
    let figure = input.figure(&title);
    let saved = figure.save(&args.out);
    progress.finish();
    saved?;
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
