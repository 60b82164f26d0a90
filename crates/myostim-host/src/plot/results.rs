//! Figures of results: synthesis reports (paper 1 Figs. 3–5) and co-actuation output
//! directories (paper 3 Figs. 3–7).

use std::path::{Path, PathBuf};

use super::{short, Bars, Columns, Figure, Panel, Series, Style};
use crate::coactuation::output::{self, CycleSummary, FatigueSummary};
pub use crate::coactuation::output::{CYCLE_SUMMARY, FATIGUE_SUMMARY};
use crate::{Error, Result};

fn table_error(origin: &Path, message: impl Into<String>) -> Error {
    Error::Table {
        origin: Some(origin.display().to_string()),
        message: message.into(),
    }
}

/// A synthesis report (`myostim synthesize --report`), as the synthesis writes it.
pub use crate::synthesis::report::Report as SynthesisReport;

/// The report's times (s).
fn t(r: &SynthesisReport) -> Vec<f64> {
    r.series.t_s.clone()
}

/// The report's series `name`, if it has it.
fn get(r: &SynthesisReport, name: &str) -> Option<Vec<f64>> {
    r.series
        .columns()
        .into_iter()
        .find(|(n, _)| n == name)
        .map(|(_, c)| c.to_vec())
}

/// The report's series `name`, empty if it has none.
fn col(r: &SynthesisReport, name: &str) -> Vec<f64> {
    get(r, name).unwrap_or_default()
}

const CRITERIA_HEADER: [&str; 7] = [
    "strategy",
    "status",
    "E_art (W)",
    "E_mus",
    "mean R_co",
    "max R_co",
    "NRMSD (%)",
];

fn criteria_row(r: &SynthesisReport) -> Vec<String> {
    vec![
        r.strategy.clone(),
        r.status.clone(),
        short(r.criteria.e_art_w),
        short(r.criteria.e_mus),
        short(r.criteria.mean_r_co),
        short(r.criteria.max_r_co),
        r.criteria.nrmsd_percent.map_or("–".into(), short),
    ]
}

/// One report (paper 1 Fig. 3 and 5): its criteria, the knee angle against its
/// reference, R_co(t), the two muscles' torques and pulse widths over time.
pub fn synthesis_figure(r: &SynthesisReport, title: &str) -> Figure {
    let t = t(r);
    let mut angle = vec![Series::new(
        "knee flexion",
        t.clone(),
        col(r, "knee_flexion_deg"),
        Style::Line,
    )];
    let reference = col(r, "reference_knee_flexion_deg");
    if reference.iter().any(|x| x.is_finite()) {
        angle.push(Series::new(
            "reference",
            t.clone(),
            reference,
            Style::Dashed,
        ));
    }
    let mut header: Vec<String> = CRITERIA_HEADER.iter().map(|s| s.to_string()).collect();
    header.push("final (deg)".into());
    let mut row = criteria_row(r);
    row.push(short(r.criteria.final_angle_deg));
    let mut panels = vec![
        Panel::table("criteria (paper 1 eqs. 15–17, 19)", vec![header, row]),
        Panel::lines("knee flexion (deg)", angle),
        Panel::lines(
            "co-contraction R_co (0–1)",
            vec![Series::new("R_co", t.clone(), col(r, "R_co"), Style::Line)],
        )
        .including(&[0.0, 1.0]),
    ];
    let torques: Vec<Series> = ["quadriceps", "hamstrings"]
        .iter()
        .filter_map(|m| {
            get(r, &format!("{m}_torque_N_m")).map(|c| Series::new(*m, t.clone(), c, Style::Line))
        })
        .collect();
    if !torques.is_empty() {
        panels.push(Panel::lines("muscle torque (N·m)", torques));
    }
    let widths: Vec<Series> = r
        .series
        .pulse_width_us
        .0
        .iter()
        .map(|(m, w)| Series::new(m.clone(), t.clone(), w.clone(), Style::Step))
        .collect();
    if !widths.is_empty() {
        panels.push(Panel::lines("pulse width (µs)", widths).including(&[0.0]));
    }
    Figure::stacked(title, "time (s)", panels)
}

/// Several reports side by side (paper 1 Fig. 5): their criteria, R_co(t), E_art and
/// E_mus normalised by their largest value, the knee angles and quadriceps widths.
pub fn synthesis_comparison_figure(reports: &[SynthesisReport], title: &str) -> Figure {
    // Strategies can repeat (e.g. two weightings): number the repeats.
    let mut names: Vec<String> = Vec::new();
    for r in reports {
        let mut name = r.strategy.clone();
        let mut k = 2;
        while names.contains(&name) {
            name = format!("{} ({k})", r.strategy);
            k += 1;
        }
        names.push(name);
    }
    let mut rows = vec![CRITERIA_HEADER.iter().map(|s| s.to_string()).collect()];
    for (r, name) in reports.iter().zip(&names) {
        let mut row = criteria_row(r);
        row[0] = name.clone();
        rows.push(row);
    }
    let mut table = Panel::table("criteria (paper 1 eqs. 15–17, 19)", rows);
    table.span = 2;
    let bars = Bars {
        categories: vec![
            "E_art / max".into(),
            "E_mus / max".into(),
            "mean R_co".into(),
        ],
        groups: reports
            .iter()
            .zip(&names)
            .zip(normalised_energies(reports))
            .map(|((r, n), (art, mus))| (n.clone(), vec![art, mus, r.criteria.mean_r_co]))
            .collect(),
    };
    let per = |name: &str, style: Style| -> Vec<Series> {
        reports
            .iter()
            .zip(&names)
            .map(|(r, n)| Series::new(n.clone(), t(r), col(r, name), style))
            .collect()
    };
    let widths: Vec<Series> = reports
        .iter()
        .zip(&names)
        .filter_map(|(r, n)| {
            get(r, "quadriceps_pulse_width_us")
                .map(|w| Series::new(n.clone(), t(r), w, Style::Step))
        })
        .collect();
    let mut panels = vec![
        table,
        Panel::lines("co-contraction R_co (0–1)", per("R_co", Style::Line))
            .including(&[0.0, 1.0])
            .titled("co-contraction rate (Fig. 5a)"),
        Panel {
            title: "energetic criteria, normalised (Fig. 5b)".into(),
            y_label: "criterion (0–1)".into(),
            bars: Some(bars),
            ..Default::default()
        },
        Panel::lines("knee flexion (deg)", per("knee_flexion_deg", Style::Line))
            .titled("knee flexion"),
    ];
    if !widths.is_empty() {
        panels.push(
            Panel::lines("pulse width (µs)", widths)
                .including(&[0.0])
                .titled("quadriceps pulse width"),
        );
    }
    for p in panels.iter_mut().skip(2) {
        p.no_legend = p.bars.is_none();
    }
    Figure::grid(title, "time (s)", panels, 2)
}

/// A co-actuation output directory (`myostim coactuate --out DIR`) of one cycle.
#[derive(Debug, Clone, PartialEq)]
pub struct CoactCycle {
    /// The cost's name (`cf1`, …).
    pub cost: String,
    /// The joints (`hip_flexion_r`, …).
    pub joints: Vec<String>,
    /// The muscles.
    pub muscles: Vec<String>,
    /// The FES unit (`mA` or `Hz`), if the profiles were written.
    pub fes_unit: Option<String>,
    /// `orthosis.csv`: pct, per joint moment, orthosis and muscle torque (N·m).
    pub orthosis: Columns,
    /// `activations.csv`: pct, one column per muscle (0–1).
    pub activations: Columns,
    /// `fes.csv`: one column per muscle in `fes_unit`, if present.
    pub fes: Option<Columns>,
    /// Orthosis share of each joint's torque (0–1), from the summary.
    pub orthosis_share: Vec<Option<f64>>,
}

/// A co-actuation output directory of a fatigue run (`--fatigue`).
#[derive(Debug, Clone, PartialEq)]
pub struct CoactFatigue {
    /// The fatigue law (`exponential`, `riener`).
    pub model: String,
    /// The cost's name.
    pub cost: String,
    /// Cycles run.
    pub cycles: usize,
    /// One cycle's period (s).
    pub period_s: f64,
    /// Frames without a solution.
    pub unsolved_frames: usize,
    /// The joints.
    pub joints: Vec<String>,
    /// The muscles.
    pub muscles: Vec<String>,
    /// `fatigue_cycles.csv`: start_s, mean_activation, mean_psi, unsolved_frames,
    /// `<joint>_orthosis_share` per cycle.
    pub cycle_table: Columns,
    /// `fatigue_orthosis.csv`: t_s, per joint orthosis and muscle torque (N·m).
    pub orthosis: Columns,
    /// `fatigue_fes.csv`, if present; its unit.
    pub fes: Option<(Columns, String)>,
}

/// E_art and E_mus of each report divided by their largest over `reports` (0 where that
/// largest is 0), as paper 1 Fig. 5b shows them.
pub fn normalised_energies(reports: &[SynthesisReport]) -> Vec<(f64, f64)> {
    let e: Vec<(f64, f64)> = reports
        .iter()
        .map(|r| (r.criteria.e_art_w, r.criteria.e_mus))
        .collect();
    normalise_energies(&e)
}

/// Pairs (E_art, E_mus) each divided by the largest of its kind (0 where that largest
/// is 0): [`normalised_energies`] of reports, or of any syntheses (Python's).
pub fn normalise_energies(e: &[(f64, f64)]) -> Vec<(f64, f64)> {
    let max_art = e.iter().map(|p| p.0).fold(0.0, f64::max);
    let max_mus = e.iter().map(|p| p.1).fold(0.0, f64::max);
    let norm = |x: f64, m: f64| if m > 0.0 { x / m } else { 0.0 };
    e.iter()
        .map(|&(a, m)| (norm(a, max_art), norm(m, max_mus)))
        .collect()
}

fn read_csv(path: &Path) -> Result<Columns> {
    Columns::parse_csv(&crate::io::read_text(path)?, path)
}

fn need(c: &Columns, name: &str, origin: &Path) -> Result<()> {
    c.get(name)
        .map(|_| ())
        .ok_or_else(|| table_error(origin, format!("no column '{name}'")))
}

/// Names, or an error when there are none.
fn some_names(names: Vec<String>, what: &str, origin: &Path) -> Result<Vec<String>> {
    if names.is_empty() {
        return Err(table_error(origin, format!("{what}: none listed")));
    }
    Ok(names)
}

impl CoactCycle {
    /// Reads the directory `dir`.
    pub fn load(dir: &Path) -> Result<Self> {
        let s = CycleSummary::read(dir)?;
        let sp = dir.join(CYCLE_SUMMARY);
        let joints = some_names(
            s.joints.iter().map(|j| j.joint.clone()).collect(),
            "joints",
            &sp,
        )?;
        let muscles = some_names(
            s.muscles.iter().map(|m| m.muscle.clone()).collect(),
            "muscles",
            &sp,
        )?;
        let op = dir.join(output::ORTHOSIS_CSV);
        let orthosis = read_csv(&op)?;
        need(&orthosis, "pct", &op)?;
        for j in &joints {
            for part in ["moment", "orthosis", "muscle"] {
                need(&orthosis, &format!("{j}_{part}_Nm"), &op)?;
            }
        }
        let ap = dir.join(output::ACTIVATIONS_CSV);
        let activations = read_csv(&ap)?;
        need(&activations, "pct", &ap)?;
        for m in &muscles {
            need(&activations, m, &ap)?;
        }
        let fp = dir.join(output::FES_CSV);
        let fes = match (&s.fes_unit, fp.exists()) {
            (Some(u), true) => {
                let f = read_csv(&fp)?;
                for m in &muscles {
                    need(&f, &format!("{m}_{u}"), &fp)?;
                }
                Some(f)
            }
            _ => None,
        };
        Ok(CoactCycle {
            orthosis_share: s.joints.iter().map(|j| j.orthosis_share).collect(),
            cost: s.cost,
            joints,
            muscles,
            fes_unit: s.fes_unit,
            orthosis,
            activations,
            fes,
        })
    }
}

impl CoactFatigue {
    /// Reads the directory `dir`.
    pub fn load(dir: &Path) -> Result<Self> {
        let s = FatigueSummary::read(dir)?;
        let sp = dir.join(FATIGUE_SUMMARY);
        let joints = some_names(
            s.orthosis_share_first_cycle
                .iter()
                .map(|j| j.joint.clone())
                .collect(),
            "orthosis_share_first_cycle",
            &sp,
        )?;
        // A NaN period (null in the file) is not positive either.
        if s.period_s.is_nan() || s.period_s <= 0.0 {
            return Err(table_error(&sp, "period_s: not a positive number"));
        }
        if s.cycles == 0 {
            return Err(table_error(&sp, "cycles: 0"));
        }
        let cp = dir.join(output::FATIGUE_CYCLES_CSV);
        let cycle_table = read_csv(&cp)?;
        for c in ["start_s", "mean_activation", "mean_psi"] {
            need(&cycle_table, c, &cp)?;
        }
        for j in &joints {
            need(&cycle_table, &format!("{j}_orthosis_share"), &cp)?;
        }
        let op = dir.join(output::FATIGUE_ORTHOSIS_CSV);
        let orthosis = read_csv(&op)?;
        need(&orthosis, "t_s", &op)?;
        for j in &joints {
            for part in ["orthosis", "muscle"] {
                need(&orthosis, &format!("{j}_{part}_Nm"), &op)?;
            }
        }
        let fp = dir.join(output::FATIGUE_FES_CSV);
        // The muscles and the unit come from the FES table's columns (`<muscle>_<unit>`
        // then `<muscle>_reach`), or from the activations' header without it.
        let (muscles, fes) = if fp.exists() {
            let f = read_csv(&fp)?;
            let reach: Vec<String> =
                f.0.iter()
                    .filter_map(|(n, _)| n.strip_suffix("_reach").map(str::to_string))
                    .collect();
            let first = reach
                .first()
                .ok_or_else(|| table_error(&fp, "no <muscle>_reach columns"))?;
            let unit =
                f.0.iter()
                    .find_map(|(n, _)| {
                        n.strip_prefix(&format!("{first}_"))
                            .filter(|u| *u != "reach")
                    })
                    .ok_or_else(|| table_error(&fp, format!("no column {first}_<unit>")))?
                    .to_string();
            for m in &reach {
                need(&f, &format!("{m}_{unit}"), &fp)?;
            }
            (reach, Some((f, unit)))
        } else {
            let ap = dir.join(output::FATIGUE_ACTIVATIONS_CSV);
            let a = read_csv(&ap)?;
            let m =
                a.0.iter()
                    .map(|(n, _)| n.clone())
                    .filter(|n| n != "t_s" && n != "status")
                    .collect();
            (m, None)
        };
        Ok(CoactFatigue {
            model: s.model,
            cost: s.cost,
            cycles: s.cycles,
            period_s: s.period_s,
            unsolved_frames: s.unsolved_frames,
            joints,
            muscles,
            cycle_table,
            orthosis,
            fes,
        })
    }

    /// Frames per cycle.
    fn frames_per_cycle(&self) -> usize {
        self.orthosis
            .get("t_s")
            .map_or(0, |t| t.len() / self.cycles.max(1))
    }

    /// The cycles drawn as profiles: the first, the last, and the two nearest to a
    /// third and two thirds of the run (paper 3 Figs. 6–7: 0, 60, 120, 180 s).
    pub fn snapshot_cycles(&self) -> Vec<usize> {
        let last = self.cycles.saturating_sub(1);
        let mut out: Vec<usize> = [0.0, 1.0 / 3.0, 2.0 / 3.0, 1.0]
            .iter()
            .map(|f| ((f * last as f64).round() as usize).min(last))
            .collect();
        out.dedup();
        out
    }
}

/// An OpenSim coordinate's name as a joint's: the side and a trailing `_angle` dropped
/// (`knee_angle_r` → `knee`, `hip_flexion_r` → `hip flexion`).
fn joint_title(j: &str) -> String {
    let j = j
        .strip_suffix("_r")
        .or_else(|| j.strip_suffix("_l"))
        .unwrap_or(j);
    j.strip_suffix("_angle").unwrap_or(j).replace('_', " ")
}

/// One cycle (paper 3 Figs. 3–5): each joint's moment shared between muscles and
/// orthosis, each muscle's activation and FES profile over the gait cycle.
pub fn coact_cycle_figure(c: &CoactCycle, title: &str) -> Figure {
    let pct = c.orthosis.get("pct").unwrap_or(&[]).to_vec();
    let col = |t: &Columns, n: &str| t.get(n).unwrap_or(&[]).to_vec();
    let mut panels = Vec::new();
    for j in &c.joints {
        let mut p = Panel::lines(
            "torque (N·m)",
            vec![
                Series::new(
                    "joint moment",
                    pct.clone(),
                    col(&c.orthosis, &format!("{j}_moment_Nm")),
                    Style::Dashed,
                ),
                Series::new(
                    "muscles",
                    pct.clone(),
                    col(&c.orthosis, &format!("{j}_muscle_Nm")),
                    Style::Line,
                ),
                Series::new(
                    "orthosis",
                    pct.clone(),
                    col(&c.orthosis, &format!("{j}_orthosis_Nm")),
                    Style::Line,
                ),
            ],
        )
        .titled(format!("{} torque (Fig. 3)", joint_title(j)));
        p.no_legend = true;
        panels.push(p);
    }
    if let Some(p) = panels.first() {
        panels.push(Panel::key("torques: key", p.series.clone()));
    }
    let mut rows = vec![vec!["joint".to_string(), "orthosis share".into()]];
    for (j, s) in c.joints.iter().zip(&c.orthosis_share) {
        rows.push(vec![
            joint_title(j),
            s.map_or("–".into(), |x| format!("{:.1} %", 100.0 * x)),
        ]);
    }
    panels.push(Panel::table(format!("cost {}", c.cost), rows));
    let apct = c.activations.get("pct").unwrap_or(&[]).to_vec();
    for (i, m) in c.muscles.iter().enumerate() {
        let mut p = Panel::lines(
            "activation (0–1)",
            vec![Series::new(
                "activation",
                apct.clone(),
                col(&c.activations, m),
                Style::Line,
            )],
        )
        .including(&[0.0])
        .titled(format!("{m} activation"));
        p.no_legend = true;
        p.new_row = i == 0;
        panels.push(p);
    }
    if let (Some(f), Some(u)) = (&c.fes, &c.fes_unit) {
        // fes.csv has no pct column: its rows are the cycle's frames, as orthosis.csv's.
        let fpct: Vec<f64> = apct
            .iter()
            .copied()
            .take(f.get("t_s").map_or(0, <[f64]>::len))
            .collect();
        for (i, m) in c.muscles.iter().enumerate() {
            let mut p = Panel::lines(
                format!("FES ({u})"),
                vec![Series::new(
                    "FES",
                    fpct.clone(),
                    col(f, &format!("{m}_{u}")),
                    Style::Line,
                )],
            )
            .titled(format!("{m} FES profile (Fig. 5)"));
            p.no_legend = true;
            p.new_row = i == 0;
            panels.push(p);
        }
    }
    Figure::grid(title, "gait cycle (%)", panels, 5)
}

/// A fatigue run (paper 3 Figs. 6–7): the orthosis share and mean activation and ψ
/// over time, the torques of the first and last cycles, each muscle's FES profile at
/// four moments of the run.
pub fn coact_fatigue_figure(f: &CoactFatigue, title: &str) -> Figure {
    let start = f.cycle_table.get("start_s").unwrap_or(&[]).to_vec();
    let col = |t: &Columns, n: &str| t.get(n).unwrap_or(&[]).to_vec();
    let time = Some("time (s)".to_string());
    let share: Vec<Series> = f
        .joints
        .iter()
        .map(|j| {
            Series::new(
                joint_title(j),
                start.clone(),
                col(&f.cycle_table, &format!("{j}_orthosis_share"))
                    .into_iter()
                    .map(|x| 100.0 * x)
                    .collect(),
                Style::Line,
            )
        })
        .collect();
    let mut p_share = Panel::lines("orthosis share (%)", share)
        .including(&[0.0, 100.0])
        .titled("orthosis share of the torque, per cycle");
    p_share.x_label = time.clone();
    p_share.span = 2;
    let mut p_mean = Panel::lines(
        "mean over muscles (0–1)",
        vec![
            Series::new(
                "activation",
                start.clone(),
                col(&f.cycle_table, "mean_activation"),
                Style::Line,
            ),
            Series::new(
                "ψ (fatigue)",
                start.clone(),
                col(&f.cycle_table, "mean_psi"),
                Style::Line,
            ),
        ],
    )
    .including(&[0.0, 1.0])
    .titled("activation and fatigue, per cycle");
    p_mean.x_label = time;
    p_mean.span = 2;
    let duration = f.cycles as f64 * f.period_s;
    let mut t = Panel::table(
        format!("{} fatigue, {}", f.model, f.cost),
        vec![
            vec!["run".into(), String::new()],
            vec!["cycles".into(), f.cycles.to_string()],
            vec!["duration".into(), format!("{duration:.1} s")],
            vec!["unsolved frames".into(), f.unsolved_frames.to_string()],
        ],
    );
    t.span = 1;
    let mut panels = vec![p_share, p_mean, t];
    let n = f.frames_per_cycle();
    let pct: Vec<f64> = (0..n).map(|i| 100.0 * i as f64 / n as f64).collect();
    let slice = |v: Vec<f64>, cycle: usize| -> Vec<f64> {
        v.get(cycle * n..(cycle + 1) * n)
            .map(<[f64]>::to_vec)
            .unwrap_or_default()
    };
    let last = f.cycles.saturating_sub(1);
    let at = |cycle: usize| format!("t = {:.0} s", cycle as f64 * f.period_s);
    for (k, j) in f.joints.iter().enumerate() {
        let mut series = Vec::new();
        for (cycle, dash) in [(0, Style::Line), (last, Style::Dashed)] {
            for part in ["muscle", "orthosis"] {
                let who = if part == "muscle" {
                    "muscles"
                } else {
                    "orthosis"
                };
                series.push(
                    Series::new(
                        format!("{who}, {}", at(cycle)),
                        pct.clone(),
                        slice(col(&f.orthosis, &format!("{j}_{part}_Nm")), cycle),
                        dash,
                    )
                    .coloured_as(who),
                );
            }
        }
        let mut p = Panel::lines("torque (N·m)", series.clone())
            .titled(format!("{} torque: first and last cycles", joint_title(j)));
        p.new_row = k == 0;
        p.no_legend = true;
        panels.push(p);
        if k + 1 == f.joints.len() {
            let mut key = Panel::key("torques: key", series);
            key.span = 2;
            panels.push(key);
        }
    }
    if let Some((fes, unit)) = &f.fes {
        for (i, m) in f.muscles.iter().enumerate() {
            let series = f
                .snapshot_cycles()
                .into_iter()
                .map(|c| {
                    Series::new(
                        at(c),
                        pct.clone(),
                        slice(col(fes, &format!("{m}_{unit}")), c),
                        Style::Line,
                    )
                })
                .collect();
            let mut p =
                Panel::lines(format!("FES ({unit})"), series).titled(format!("{m} FES profile"));
            p.new_row = i == 0;
            p.no_legend = i > 0;
            panels.push(p);
        }
    }
    Figure::grid(title, "gait cycle (%)", panels, 5)
}

/// A co-actuation directory's kind: which summary it holds. `path` may be the
/// directory or one of its summary files.
pub fn coact_dir(path: &Path) -> Option<(PathBuf, bool, bool)> {
    let dir = if path.is_dir() {
        path.to_path_buf()
    } else {
        let name = path.file_name()?.to_str()?;
        if name != CYCLE_SUMMARY && name != FATIGUE_SUMMARY {
            return None;
        }
        path.parent()?.to_path_buf()
    };
    let cycle = dir.join(CYCLE_SUMMARY).is_file();
    let fatigue = dir.join(FATIGUE_SUMMARY).is_file();
    Some((dir, cycle, fatigue))
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::Value;

    fn cols(v: &[(&str, Vec<f64>)]) -> Columns {
        Columns(v.iter().map(|(n, c)| (n.to_string(), c.clone())).collect())
    }

    fn report(strategy: &str, e_art: f64, e_mus: f64, reference: bool) -> SynthesisReport {
        let mut v = serde_json::json!({
            "strategy": strategy,
            "status": "converged",
            "criteria": {"E_art_W": e_art, "E_mus": e_mus, "mean_R_co": 0.25, "max_R_co": 0.5,
                         "NRMSD_percent": 1.5, "final_angle_deg": 45.0},
            "series": {
                "t_s": [0.0, 1.0, 2.0],
                "knee_flexion_deg": [90.0, 60.0, 45.0],
                "reference_knee_flexion_deg": [90.0, 62.0, 45.0],
                "R_co": [0.0, 0.5, 0.25],
                "quadriceps_torque_N_m": [0.0, 2.0, 3.0],
                "hamstrings_torque_N_m": [0.0, 1.0, 0.5],
                "quadriceps_pulse_width_us": [0.0, 100.0, 200.0],
                "every_rows": 5,
            },
        });
        if !reference {
            v["series"]["reference_knee_flexion_deg"] = Value::Null;
            v["criteria"]["NRMSD_percent"] = Value::Null;
        }
        SynthesisReport::from_value(v, Path::new("r.json")).unwrap()
    }

    /// Fig. 5b's normalisation: each energy over its largest; 0 where all are 0.
    #[test]
    fn energies_are_normalised_by_their_largest() {
        let rs = [report("a", 2.0, 0.5, true), report("b", 4.0, 0.25, true)];
        assert_eq!(normalised_energies(&rs), vec![(0.5, 1.0), (1.0, 0.5)]);
        let zero = [report("a", 0.0, 0.0, true)];
        assert_eq!(normalised_energies(&zero), vec![(0.0, 0.0)]);
    }

    #[test]
    fn a_report_figure_draws_its_series_and_criteria() {
        let r = report("tracking", 0.5, 0.2, true);
        let f = synthesis_figure(&r, "t");
        let labels: Vec<&str> = f.panels.iter().map(|p| p.y_label.as_str()).collect();
        assert_eq!(
            labels,
            [
                "",
                "knee flexion (deg)",
                "co-contraction R_co (0–1)",
                "muscle torque (N·m)",
                "pulse width (µs)"
            ]
        );
        assert_eq!(
            f.panels[0].table[1],
            [
                "tracking",
                "converged",
                "0.5000",
                "0.2000",
                "0.2500",
                "0.5000",
                "1.500",
                "45.00"
            ]
        );
        assert_eq!(f.panels[1].series[1].y, vec![90.0, 62.0, 45.0]);
        assert_eq!(f.panels[1].series[1].style, Style::Dashed);
        assert_eq!(f.panels[2].series[0].y, vec![0.0, 0.5, 0.25]);
        assert_eq!(f.panels[2].y_include, vec![0.0, 1.0]);
        assert_eq!(f.panels[3].series[1].y, vec![0.0, 1.0, 0.5]);
        assert_eq!(f.panels[4].series[0].label, "quadriceps");
        assert_eq!(f.panels[4].series[0].style, Style::Step);
        // Without a reference: one line, no NRMSD.
        let f = synthesis_figure(&report("point-to-point", 1.0, 0.1, false), "t");
        assert_eq!(f.panels[1].series.len(), 1);
        assert_eq!(f.panels[0].table[1][6], "–");
    }

    #[test]
    fn reports_side_by_side_normalise_the_energies() {
        let rs = [
            report("tracking", 0.5, 0.2, true),
            report("tracking", 1.0, 0.1, true),
            report("point-to-point", 0.25, 0.05, false),
        ];
        let f = synthesis_comparison_figure(&rs, "t");
        let bars = f.panels[2].bars.as_ref().unwrap();
        let names: Vec<&str> = bars.groups.iter().map(|g| g.0.as_str()).collect();
        assert_eq!(names, ["tracking", "tracking (2)", "point-to-point"]);
        assert_eq!(bars.groups[0].1, vec![0.5, 1.0, 0.25]);
        assert_eq!(bars.groups[1].1, vec![1.0, 0.5, 0.25]);
        assert_eq!(bars.groups[2].1, vec![0.25, 0.25, 0.25]);
        assert_eq!(f.panels[1].series[2].y, vec![0.0, 0.5, 0.25]);
        assert_eq!(f.columns, 2);
    }

    #[test]
    fn a_cycle_figure_draws_the_directory_columns() {
        let pct = vec![0.0, 50.0, 100.0];
        let c = CoactCycle {
            cost: "cf1".into(),
            joints: vec!["knee_angle_r".into()],
            muscles: vec!["vas_lat_r".into(), "bifemsh_r".into()],
            fes_unit: Some("mA".into()),
            orthosis: cols(&[
                ("pct", pct.clone()),
                ("knee_angle_r_moment_Nm", vec![3.0, 5.0, f64::NAN]),
                ("knee_angle_r_orthosis_Nm", vec![1.0, 2.0, f64::NAN]),
                ("knee_angle_r_muscle_Nm", vec![2.0, 3.0, f64::NAN]),
            ]),
            activations: cols(&[
                ("pct", pct.clone()),
                ("vas_lat_r", vec![0.1, 0.2, 0.3]),
                ("bifemsh_r", vec![0.0, 0.5, 0.0]),
            ]),
            fes: Some(cols(&[
                ("t_s", vec![0.0, 0.5, 1.0]),
                ("vas_lat_r_mA", vec![20.0, 30.0, 40.0]),
                ("bifemsh_r_mA", vec![20.0, 45.0, 20.0]),
            ])),
            orthosis_share: vec![Some(0.4)],
        };
        let f = coact_cycle_figure(&c, "t");
        // Joint, key, table, two activations, two FES profiles.
        assert_eq!(f.panels.len(), 7);
        let knee = &f.panels[0];
        assert_eq!(knee.title, "knee torque (Fig. 3)");
        for (name, title) in [
            ("knee_angle_r", "knee"),
            ("hip_flexion", "hip flexion"),
            ("ankle_angle_l", "ankle"),
            ("lumbar_bending", "lumbar bending"),
        ] {
            assert_eq!(joint_title(name), title);
        }
        let by = |l: &str| knee.series.iter().find(|s| s.label == l).unwrap();
        assert_eq!(by("muscles").y[..2], [2.0, 3.0]);
        assert_eq!(by("orthosis").y[..2], [1.0, 2.0]);
        assert_eq!(by("joint moment").style, Style::Dashed);
        assert_eq!(f.panels[2].table[1], vec!["knee", "40.0 %"]);
        assert!(f.panels[3].new_row && f.panels[5].new_row);
        assert_eq!(f.panels[4].series[0].y, vec![0.0, 0.5, 0.0]);
        assert_eq!(f.panels[6].series[0].y, vec![20.0, 45.0, 20.0]);
        assert_eq!(f.panels[6].series[0].x, pct);
        assert_eq!(f.panels[6].y_label, "FES (mA)");
    }

    #[test]
    fn a_fatigue_figure_slices_cycles() {
        // 4 cycles of 2 frames.
        let t: Vec<f64> = (0..8).map(|i| f64::from(i) * 0.5).collect();
        let stim: Vec<f64> = (0..8).map(f64::from).collect();
        let f = CoactFatigue {
            model: "exponential".into(),
            cost: "cf1".into(),
            cycles: 4,
            period_s: 1.0,
            unsolved_frames: 0,
            joints: vec!["hip_flexion_r".into()],
            muscles: vec!["rect_fem_r".into()],
            cycle_table: cols(&[
                ("start_s", vec![0.0, 1.0, 2.0, 3.0]),
                ("mean_activation", vec![0.1; 4]),
                ("mean_psi", vec![1.0, 0.9, 0.8, 0.7]),
                ("hip_flexion_r_orthosis_share", vec![0.5, 0.6, 0.7, 0.8]),
            ]),
            orthosis: cols(&[
                ("t_s", t.clone()),
                ("hip_flexion_r_orthosis_Nm", stim.clone()),
                ("hip_flexion_r_muscle_Nm", stim.iter().map(|x| -x).collect()),
            ]),
            fes: Some((cols(&[("t_s", t), ("rect_fem_r_mA", stim)]), "mA".into())),
        };
        assert_eq!(f.snapshot_cycles(), vec![0, 1, 2, 3]);
        let fig = coact_fatigue_figure(&f, "t");
        assert_eq!(fig.panels[0].series[0].y, vec![50.0, 60.0, 70.0, 80.0]);
        let hip = &fig.panels[3];
        let by = |l: &str| hip.series.iter().find(|s| s.label == l).unwrap();
        assert_eq!(by("orthosis, t = 0 s").y, vec![0.0, 1.0]);
        assert_eq!(by("muscles, t = 3 s").y, vec![-6.0, -7.0]);
        assert_eq!(by("muscles, t = 3 s").style, Style::Dashed);
        assert_eq!(by("muscles, t = 3 s").colour_of.as_deref(), Some("muscles"));
        let prof = fig.panels.last().unwrap();
        assert_eq!(prof.title, "rect_fem_r FES profile");
        assert_eq!(prof.series[2].label, "t = 2 s");
        assert_eq!(prof.series[2].y, vec![4.0, 5.0]);
        assert_eq!(prof.series[2].x, vec![0.0, 50.0]);
        // Of a long run, four moments: first, last, a third and two thirds.
        let long = CoactFatigue { cycles: 146, ..f };
        assert_eq!(long.snapshot_cycles(), vec![0, 48, 97, 145]);
    }
}
