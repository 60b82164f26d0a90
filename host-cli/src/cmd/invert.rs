//! `myostim invert`.

use anyhow::{Context, Result};
use myostim_core::inversion::Modulation;
use myostim_host::csvtable::CsvTable;
use myostim_host::invert::{hammerstein, invert_table, profile_ceiling, StimulusKind};

use crate::cli::{IntensityUnit, InvertArgs};

pub fn run(args: &InvertArgs, quiet: bool) -> Result<()> {
    crate::cmd::check_paths(
        &[("--input", Some(&args.input))],
        &[("--out", Some(&args.out))],
        args.json,
    )?;
    let quiet = quiet || crate::cmd::to_stdout(&[Some(&args.out)]);
    let model = hammerstein(
        args.threshold,
        args.saturation,
        args.fusion_frequency_hz,
        args.a2,
        args.r_hz,
        args.te_s,
        args.t_rise_s,
        args.t_fall_s,
    )?;
    let (modulation, name) = match (args.frequency_hz, args.intensity) {
        (Some(f), _) => (
            Modulation::Intensity { frequency_hz: f },
            match args.unit {
                IntensityUnit::Ma => "amplitude_mA",
                IntensityUnit::Us => "pulse_width_us",
            },
        ),
        (None, Some(i)) => (
            Modulation::Frequency {
                intensity: i,
                max_frequency_hz: args.max_frequency_hz,
            },
            "frequency_Hz",
        ),
        // clap requires one of them.
        (None, None) => anyhow::bail!("give --frequency-hz or --intensity"),
    };
    let limits = match &args.limits {
        Some(p) => Some(myostim_host::limits::load(Some(p))?),
        None => None,
    };
    let ceiling = profile_ceiling(&modulation, args.unit == IntensityUnit::Us, limits.as_ref())?;
    let table = CsvTable::load(&args.input)?;
    let mut inv = invert_table(&model, modulation, &table, args.smoothing)
        .with_context(|| format!("input {}", args.input.display()))?;
    let limited = inv.limit(ceiling);
    let unit = StimulusKind::of(&modulation, args.unit == IntensityUnit::Us).unit();
    if limited > 0 && !quiet {
        eprintln!(
            "warning: {limited} sample(s) asked for more than {ceiling} {unit} and were held to it (column 'limited')"
        );
    }
    myostim_host::io::write_atomic(&args.out, |w| inv.write_csv(w, name))?;
    let s = inv.summary;
    if args.json {
        let v = serde_json::json!({
            "samples": inv.t_s.len(),
            "reached": s.reached,
            "below_zero": s.below_zero,
            "above_saturation": s.above_saturation,
            "limited": limited,
            "ceiling": ceiling,
            "first_unreachable_t_s": s.first_unreachable.and_then(|i| inv.t_s.get(i)),
        });
        println!("{v}");
    } else if !quiet {
        println!(
            "inverted {} samples: {} reached, {} below zero (lowest stimulus given), {} above saturation (saturating stimulus given)",
            inv.t_s.len(),
            s.reached,
            s.below_zero,
            s.above_saturation
        );
        if let Some(t) = s.first_unreachable.and_then(|i| inv.t_s.get(i)) {
            println!("warning: the request is unreachable from t = {t} s on (first such sample)");
        }
        println!("wrote {}", args.out.display());
    }
    Ok(())
}
