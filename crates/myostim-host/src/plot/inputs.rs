//! What `myostim plot` reads and the figures it builds from each input: trajectories,
//! patterns, supervised pulses, OpenSim tables, synthesis reports and co-actuation
//! directories.

use std::path::Path;

use super::*;
use crate::csvtable::{CsvRules, TextTable};
use crate::opensim::StoTable;
use crate::pattern::StimPattern;
use crate::{Error, Result};

/// Named numeric columns read from a CSV or JSON file.
#[derive(Debug, Clone, PartialEq)]
pub struct Columns(pub Vec<(String, Vec<f64>)>);

impl Columns {
    /// The column `name`, if any.
    pub fn get(&self, name: &str) -> Option<&[f64]> {
        self.0
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, c)| c.as_slice())
    }

    /// Parses CSV ([`crate::csvtable::TextTable`]) of numbers, an empty field NaN (no
    /// value); errors name the file, the line and the column.
    pub fn parse_csv(text: &str, origin: &Path) -> Result<Self> {
        let t = TextTable::parse(
            text,
            Some(origin.display().to_string()),
            &CsvRules {
                columns: None,
                quoted_names: true,
            },
        )?;
        let cols = t.columns(TextTable::value)?;
        Ok(Columns(t.names.into_iter().zip(cols).collect()))
    }
}

/// An input the `plot` command can draw.
#[derive(Debug, Clone)]
pub enum PlotInput {
    /// A trajectory from `simulate` (CSV or JSON columns).
    Trajectory(Columns),
    /// A stimulation pattern.
    Pattern(StimPattern),
    /// A supervised pulse list (`pattern supervise --out`).
    Pulses(Columns),
    /// An OpenSim `.sto`/`.mot` table.
    OpenSim(StoTable),
    /// One or more synthesis reports (`synthesize --report`); several are compared.
    Synthesis(Vec<SynthesisReport>),
    /// A co-actuation output directory of one cycle (`coactuate --out`).
    Coactuation(Box<CoactCycle>),
    /// A co-actuation output directory of a fatigue run (`coactuate --fatigue --out`).
    CoactuationFatigue(Box<CoactFatigue>),
}

/// What an input is, when told rather than detected (`myostim plot --kind`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlotKind {
    /// A trajectory (CSV or JSON columns).
    Trajectory,
    /// A pattern (JSON).
    Pattern,
    /// A supervised pulse list (CSV).
    Pulses,
    /// An OpenSim `.sto`/`.mot` table.
    OpenSim,
    /// A synthesis report (JSON).
    Synthesis,
    /// A co-actuation directory of one cycle.
    Coactuation,
    /// A co-actuation directory of a fatigue run.
    CoactuationFatigue,
}

impl PlotInput {
    /// Reads `path` and tells its kind from its content.
    pub fn load(path: &Path) -> Result<Self> {
        Self::load_as(std::slice::from_ref(&path.to_path_buf()), None)
    }

    /// Reads `paths` as `kind`, or tells the kind from the content: a directory (or its
    /// `summary.json` / `fatigue_summary.json`) is a co-actuation result, a JSON object
    /// with `strategy` and `criteria` a synthesis report. Several paths must all be
    /// synthesis reports (drawn side by side).
    pub fn load_as(paths: &[std::path::PathBuf], kind: Option<PlotKind>) -> Result<Self> {
        let Some(first) = paths.first() else {
            return Err(Error::Table {
                origin: None,
                message: "nothing to plot: no input".into(),
            });
        };
        if paths.len() > 1 {
            if kind.is_some_and(|k| k != PlotKind::Synthesis) {
                return Err(Error::Table {
                    origin: Some(first.display().to_string()),
                    message: "several inputs can only be synthesis reports".into(),
                });
            }
            let mut reports = Vec::new();
            for p in paths {
                reports.push(SynthesisReport::read(p)?);
            }
            return Ok(PlotInput::Synthesis(reports));
        }
        let path = first.as_path();
        let origin = Some(path.display().to_string());
        let coact = results::coact_dir(path);
        let named = path.file_name().and_then(|n| n.to_str());
        match (kind, &coact) {
            (Some(PlotKind::Coactuation), Some((dir, ..))) => {
                return Ok(PlotInput::Coactuation(Box::new(CoactCycle::load(dir)?)))
            }
            (Some(PlotKind::CoactuationFatigue), Some((dir, ..))) => {
                return Ok(PlotInput::CoactuationFatigue(Box::new(CoactFatigue::load(
                    dir,
                )?)))
            }
            (None, Some((dir, cycle, fatigue))) if path.is_dir() || named.is_some() => {
                let by_name = (!path.is_dir()).then_some(named).flatten();
                return match (by_name, cycle, fatigue) {
                    (Some(results::FATIGUE_SUMMARY), ..) | (None, false, true) => Ok(
                        PlotInput::CoactuationFatigue(Box::new(CoactFatigue::load(dir)?)),
                    ),
                    (Some(_), ..) | (None, true, false) => {
                        Ok(PlotInput::Coactuation(Box::new(CoactCycle::load(dir)?)))
                    }
                    (None, true, true) => Err(Error::Table {
                        origin,
                        message: "holds both a cycle run (summary.json) and a fatigue run (fatigue_summary.json): choose one with --kind coactuation or --kind coactuation-fatigue".into(),
                    }),
                    (None, false, false) => Err(Error::Table {
                        origin,
                        message: format!(
                            "a directory that is not a co-actuation result: neither {} nor {} in it",
                            results::CYCLE_SUMMARY,
                            results::FATIGUE_SUMMARY
                        ),
                    }),
                };
            }
            (Some(PlotKind::Coactuation | PlotKind::CoactuationFatigue), None) => {
                return Err(Error::Table {
                    origin,
                    message: "a co-actuation result is a directory (coactuate --out)".into(),
                })
            }
            _ => {}
        }
        let text = crate::io::read_text(path)?;
        let first = text.lines().next().unwrap_or("").trim();
        let json = || -> Result<serde_json::Value> {
            serde_json::from_str(&text).map_err(|e| Error::Table {
                origin: origin.clone(),
                message: format!("not valid JSON: {e}"),
            })
        };
        match kind {
            Some(PlotKind::Synthesis) => {
                return SynthesisReport::from_value(json()?, path)
                    .map(|r| PlotInput::Synthesis(vec![r]))
            }
            Some(PlotKind::Pattern) => {
                return StimPattern::from_json(&text)
                    .map(PlotInput::Pattern)
                    .map_err(|e| e.with_origin(path))
            }
            Some(PlotKind::OpenSim) => {
                return StoTable::parse(&text, Some(path)).map(PlotInput::OpenSim)
            }
            Some(PlotKind::Pulses) => {
                let c = Columns::parse_csv(&text, path)?;
                for need in ["t_us", "channel", "phase_width_us", "amplitude_mA"] {
                    if c.get(need).is_none() {
                        return Err(Error::Table {
                            origin,
                            message: format!("pulse list without a '{need}' column"),
                        });
                    }
                }
                return Ok(PlotInput::Pulses(c));
            }
            Some(PlotKind::Trajectory) if !text.trim_start().starts_with('{') => {
                return Self::trajectory(Columns::parse_csv(&text, path)?, path)
            }
            _ => {}
        }
        if text.trim_start().starts_with('{') {
            let v = json()?;
            if v.get("format").and_then(|f| f.as_str()) == Some(crate::pattern::FORMAT) {
                return StimPattern::from_json(&text)
                    .map(PlotInput::Pattern)
                    .map_err(|e| e.with_origin(path));
            }
            if let Some(cols) = v.get("columns").and_then(|c| c.as_object()) {
                let mut out = Vec::new();
                for (name, c) in cols {
                    let arr = c.as_array().ok_or_else(|| Error::Table {
                        origin: origin.clone(),
                        message: format!("columns.{name}: not an array"),
                    })?;
                    out.push((
                        name.clone(),
                        arr.iter().map(|x| x.as_f64().unwrap_or(f64::NAN)).collect(),
                    ));
                }
                return Self::trajectory(Columns(out), path);
            }
            if v.get("strategy").is_some() && v.get("criteria").is_some() {
                return SynthesisReport::from_value(v, path).map(|r| PlotInput::Synthesis(vec![r]));
            }
            return Err(Error::Table {
                origin,
                message: "JSON that is neither a pattern (\"format\": \"myostim-pattern\"), a trajectory (\"columns\") nor a synthesis report (\"strategy\", \"criteria\")".into(),
            });
        }
        if text.lines().any(|l| l.trim() == "endheader") {
            return StoTable::parse(&text, Some(path)).map(PlotInput::OpenSim);
        }
        if first == crate::supervise::PULSES_HEADER {
            return Columns::parse_csv(&text, path).map(PlotInput::Pulses);
        }
        if first.starts_with("t_s,") {
            return Self::trajectory(Columns::parse_csv(&text, path)?, path);
        }
        Err(Error::Table {
            origin,
            message: format!(
                "cannot tell what to plot: expected a trajectory (CSV starting with t_s, or JSON columns), a pattern (JSON), a pulse list (CSV: {}), an OpenSim .sto/.mot, a synthesis report (JSON) or a co-actuation output directory",
                crate::supervise::PULSES_HEADER
            ),
        })
    }

    fn trajectory(c: Columns, path: &Path) -> Result<Self> {
        for need in ["t_s", "knee_flexion_deg"] {
            if c.get(need).is_none() {
                return Err(Error::Table {
                    origin: Some(path.display().to_string()),
                    message: format!("trajectory without a '{need}' column"),
                });
            }
        }
        Ok(PlotInput::Trajectory(c))
    }

    /// The ready figure for this input; `title` names it (e.g. the file's name).
    pub fn figure(&self, title: &str) -> Figure {
        match self {
            PlotInput::Trajectory(c) => trajectory_figure(c, title),
            PlotInput::Pattern(p) => pattern_figure(p, title),
            PlotInput::Pulses(c) => pulses_figure(c, title),
            PlotInput::OpenSim(t) => opensim_figure(t, title),
            PlotInput::Synthesis(r) if r.len() == 1 => results::synthesis_figure(&r[0], title),
            PlotInput::Synthesis(r) => results::synthesis_comparison_figure(r, title),
            PlotInput::Coactuation(c) => results::coact_cycle_figure(c, title),
            PlotInput::CoactuationFatigue(f) => results::coact_fatigue_figure(f, title),
        }
    }

    /// What kind of input it is (`trajectory`, `pattern`, `pulses`, `opensim`,
    /// `synthesis`, `coactuation`, `coactuation-fatigue`).
    pub fn kind(&self) -> &'static str {
        match self {
            PlotInput::Trajectory(_) => "trajectory",
            PlotInput::Pattern(_) => "pattern",
            PlotInput::Pulses(_) => "pulses",
            PlotInput::OpenSim(_) => "opensim",
            PlotInput::Synthesis(_) => "synthesis",
            PlotInput::Coactuation(_) => "coactuation",
            PlotInput::CoactuationFatigue(_) => "coactuation-fatigue",
        }
    }
}

/// The column of the reference knee flexion a trajectory may carry (degrees).
pub const REFERENCE_COLUMN: &str = "reference_knee_flexion_deg";

/// Knee flexion (and its reference), muscle forces, recruitment over time.
pub fn trajectory_figure(c: &Columns, title: &str) -> Figure {
    let t = c.get("t_s").unwrap_or(&[]).to_vec();
    let mut angle = vec![Series::new(
        "knee flexion",
        t.clone(),
        c.get("knee_flexion_deg").unwrap_or(&[]).to_vec(),
        Style::Line,
    )];
    if let Some(r) = c.get(REFERENCE_COLUMN) {
        angle.push(Series::new(
            "reference",
            t.clone(),
            r.to_vec(),
            Style::Dashed,
        ));
    }
    let pick = |suffix: &str| -> Vec<Series> {
        c.0.iter()
            .filter_map(|(n, v)| {
                n.strip_suffix(suffix)
                    .map(|m| Series::new(m, t.clone(), v.clone(), Style::Line))
            })
            .collect()
    };
    let mut panels = vec![Panel::lines("knee flexion (deg)", angle)];
    for (suffix, label) in [
        ("_force_N", "muscle force (N)"),
        ("_recruitment", "recruitment (0–1)"),
    ] {
        let s = pick(suffix);
        if !s.is_empty() {
            panels.push(Panel::lines(label, s));
        }
    }
    Figure::stacked(title, "time (s)", panels)
}

/// Pulse width and amplitude per muscle over time (piecewise constant, as played).
pub fn pattern_figure(p: &StimPattern, title: &str) -> Figure {
    let end = p.duration_s();
    let mut pw = Vec::new();
    let mut amp = Vec::new();
    for c in p.to_arrays() {
        let mut t = c.t_s.clone();
        t.push(end);
        let mut w = c.pulse_width_us.clone();
        w.push(*w.last().unwrap_or(&0.0));
        let mut a = c.amplitude_ma.clone();
        a.push(*a.last().unwrap_or(&0.0));
        pw.push(Series::new(c.muscle.clone(), t.clone(), w, Style::Step));
        amp.push(Series::new(c.muscle, t, a, Style::Step));
    }
    Figure::stacked(
        title,
        "time (s)",
        vec![
            Panel::lines("pulse width (µs)", pw),
            Panel::lines("amplitude (mA)", amp),
        ],
    )
}

/// Each supervised pulse's phase width and amplitude, per channel, at its instant.
pub fn pulses_figure(c: &Columns, title: &str) -> Figure {
    let t = c.get("t_us").unwrap_or(&[]);
    let ch = c.get("channel").unwrap_or(&[]);
    let mut channels: Vec<u64> = ch.iter().map(|x| *x as u64).collect();
    channels.sort_unstable();
    channels.dedup();
    let mut width = Vec::new();
    let mut amp = Vec::new();
    for k in channels {
        let idx: Vec<usize> = (0..ch.len()).filter(|&i| ch[i] as u64 == k).collect();
        let ts: Vec<f64> = idx.iter().map(|&i| t[i] * 1e-6).collect();
        let col = |name: &str| -> Vec<f64> {
            let v = c.get(name).unwrap_or(&[]);
            idx.iter()
                .map(|&i| v.get(i).copied().unwrap_or(f64::NAN))
                .collect()
        };
        width.push(Series::new(
            format!("channel {k}"),
            ts.clone(),
            col("phase_width_us"),
            Style::Points,
        ));
        amp.push(Series::new(
            format!("channel {k}"),
            ts,
            col("amplitude_mA"),
            Style::Points,
        ));
    }
    Figure::stacked(
        title,
        "time (s)",
        vec![
            Panel::lines("phase width (µs)", width),
            Panel::lines("amplitude (mA)", amp),
        ],
    )
}

/// Every column of an OpenSim table over time, in one panel.
pub fn opensim_figure(t: &StoTable, title: &str) -> Figure {
    let time = t.time().to_vec();
    let series = t
        .labels
        .iter()
        .zip(&t.columns)
        .skip(1)
        .map(|(l, c)| Series::new(l.clone(), time.clone(), c.clone(), Style::Line))
        .collect();
    let unit = if t.in_degrees {
        "value (angles in degrees)"
    } else {
        "value (angles in radians)"
    };
    Figure::stacked(title, "time (s)", vec![Panel::lines(unit, series)])
}
