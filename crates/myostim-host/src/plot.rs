//! Pictures of myostim's results, in pure Rust (plotters): PNG or SVG, chosen by the
//! output file's extension, written atomically.
//!
//! The API is small: a [`Figure`] is a title, an x axis and stacked [`Panel`]s sharing
//! it, each with [`Series`] (solid, dashed, step or point styles); [`Figure::save`]
//! draws it. The inputs the CLI knows ([`PlotInput`]) each have a ready figure:
//!
//! * a trajectory (CSV or JSON from `simulate`): knee flexion (with its reference when
//!   a `reference_knee_flexion_deg` column is present), muscle forces, recruitment;
//! * a pattern (JSON): pulse width and amplitude per muscle over time;
//! * a supervised pulse list (CSV from `pattern supervise`): each pulse's phase width and
//!   amplitude per channel;
//! * an OpenSim `.sto`/`.mot` table: every column over time.
//!
//! Text in PNG files is drawn with DejaVu Sans, embedded in the library (its licence is
//! in `assets/fonts/`), so no system font is needed; SVG files carry text as `<text>`
//! (laid out with the same font's metrics).

use std::path::Path;
use std::sync::Once;

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::opensim::StoTable;
use crate::pattern::StimPattern;
use crate::{Error, Result};

const FONT: &[u8] = include_bytes!("../assets/fonts/DejaVuSans.ttf");
const FAMILY: &str = "sans-serif";

/// Line colours, in series order (Tableau 10).
const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
];

/// How a series is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Style {
    /// A solid line through the points.
    Line,
    /// A dashed line (references, targets).
    Dashed,
    /// A piecewise-constant line: each value holds until the next point's x.
    Step,
    /// A dot per point (events, pulses).
    Points,
}

/// One named series of (x, y) points.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// The legend's text.
    pub label: String,
    /// x values (the figure's x unit).
    pub x: Vec<f64>,
    /// y values (the panel's y unit).
    pub y: Vec<f64>,
    /// How it is drawn.
    pub style: Style,
}

impl Series {
    /// A series.
    pub fn new(label: impl Into<String>, x: Vec<f64>, y: Vec<f64>, style: Style) -> Self {
        Series {
            label: label.into(),
            x,
            y,
            style,
        }
    }
}

/// One panel: a y axis and its series.
#[derive(Debug, Clone, PartialEq)]
pub struct Panel {
    /// The y axis' label, with its unit (`knee flexion (deg)`).
    pub y_label: String,
    /// The series, drawn in order (colours from a fixed palette, one per label across
    /// the figure).
    pub series: Vec<Series>,
}

/// A figure: panels stacked over a shared x axis.
#[derive(Debug, Clone, PartialEq)]
pub struct Figure {
    /// The title.
    pub title: String,
    /// The x axis' label, with its unit (`time (s)`).
    pub x_label: String,
    /// The panels, top to bottom.
    pub panels: Vec<Panel>,
}

fn draw_error(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::Io {
        action: "cannot draw",
        path: path.to_path_buf(),
        error: std::io::Error::other(e.to_string()),
    }
}

fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // The embedded font is a valid TrueType file; if it were not, text would be
        // missing from PNG files, which the tests would see.
        let _ = plotters::style::register_font(FAMILY, FontStyle::Normal, FONT);
    });
}

fn range(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    (lo <= hi).then_some((lo, hi))
}

fn padded((lo, hi): (f64, f64)) -> (f64, f64) {
    if hi - lo < 1e-12 * lo.abs().max(1.0) {
        (lo - 1.0, hi + 1.0)
    } else {
        let p = 0.05 * (hi - lo);
        (lo - p, hi + p)
    }
}

impl Figure {
    /// Pixel size: 1000 wide, 260 per panel plus the title.
    pub fn size(&self) -> (u32, u32) {
        (1000, 60 + 260 * self.panels.len().max(1) as u32)
    }

    fn check(&self, path: &Path) -> Result<()> {
        if self.panels.is_empty() || self.panels.iter().all(|p| p.series.is_empty()) {
            return Err(draw_error(path, "nothing to draw: no series"));
        }
        for p in &self.panels {
            for s in &p.series {
                if s.x.len() != s.y.len() {
                    return Err(draw_error(
                        path,
                        format!(
                            "series '{}': {} x values, {} y values",
                            s.label,
                            s.x.len(),
                            s.y.len()
                        ),
                    ));
                }
            }
        }
        Ok(())
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, path: &Path) -> Result<()> {
        let e = |x: plotters::drawing::DrawingAreaErrorKind<DB::ErrorType>| draw_error(path, x);
        root.fill(&WHITE).map_err(e)?;
        let (top, body) = root.split_vertically(50);
        top.titled(&self.title, (FAMILY, 24).into_font())
            .map_err(e)?;
        let x_range = padded(
            range(
                self.panels
                    .iter()
                    .flat_map(|p| p.series.iter().flat_map(|s| s.x.iter().copied())),
            )
            .unwrap_or((0.0, 1.0)),
        );
        let x_range = (x_range.0.max(self.min_x()), x_range.1);
        let areas = body.split_evenly((self.panels.len(), 1));
        // One colour per label across the panels, so a muscle keeps its colour.
        let mut labels: Vec<&str> = Vec::new();
        for s in self.panels.iter().flat_map(|p| &p.series) {
            if !labels.contains(&s.label.as_str()) {
                labels.push(&s.label);
            }
        }
        for (area, panel) in areas.iter().zip(&self.panels) {
            let (lo, hi) = padded(
                range(panel.series.iter().flat_map(|s| s.y.iter().copied())).unwrap_or((0.0, 1.0)),
            );
            // Room above the data for the legend.
            let rows = panel.series.len() as f64;
            let y_range = (lo, hi + (hi - lo) * (0.15 + 0.12 * rows));
            let mut chart = ChartBuilder::on(area)
                .margin_left(10)
                .margin_right(25)
                .margin_top(8)
                .x_label_area_size(45)
                .y_label_area_size(75)
                .build_cartesian_2d(x_range.0..x_range.1, y_range.0..y_range.1)
                .map_err(e)?;
            chart
                .configure_mesh()
                .light_line_style(WHITE.mix(0.0))
                .bold_line_style(BLACK.mix(0.12))
                .x_desc(&self.x_label)
                .y_desc(&panel.y_label)
                .label_style((FAMILY, 15))
                .axis_desc_style((FAMILY, 17))
                .draw()
                .map_err(e)?;
            for s in &panel.series {
                let k = labels.iter().position(|l| *l == s.label).unwrap_or(0);
                let c = PALETTE[k % PALETTE.len()];
                let pts: Vec<(f64, f64)> =
                    s.x.iter()
                        .zip(&s.y)
                        .filter(|(x, y)| x.is_finite() && y.is_finite())
                        .map(|(x, y)| (*x, *y))
                        .collect();
                let stroke = c.stroke_width(2);
                let anno = match s.style {
                    Style::Line => chart.draw_series(LineSeries::new(pts, stroke)).map_err(e)?,
                    Style::Dashed => chart
                        .draw_series(DashedLineSeries::new(pts, 8, 6, stroke))
                        .map_err(e)?,
                    Style::Step => {
                        let mut stepped = Vec::with_capacity(2 * pts.len());
                        for w in pts.windows(2) {
                            stepped.push(w[0]);
                            stepped.push((w[1].0, w[0].1));
                        }
                        if let Some(l) = pts.last() {
                            stepped.push(*l);
                        }
                        chart
                            .draw_series(LineSeries::new(stepped, stroke))
                            .map_err(e)?
                    }
                    Style::Points => chart
                        .draw_series(pts.into_iter().map(|p| Circle::new(p, 3, c.filled())))
                        .map_err(e)?,
                };
                anno.label(s.label.clone()).legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 22, y)], c.stroke_width(3))
                });
            }
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::UpperRight)
                .label_font((FAMILY, 15))
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK.mix(0.4))
                .draw()
                .map_err(e)?;
        }
        root.present().map_err(e)?;
        Ok(())
    }

    fn min_x(&self) -> f64 {
        // Time axes start at 0 rather than in the padding before it.
        let lo = range(
            self.panels
                .iter()
                .flat_map(|p| p.series.iter().flat_map(|s| s.x.iter().copied())),
        )
        .map_or(0.0, |r| r.0);
        if lo >= 0.0 {
            0.0
        } else {
            f64::NEG_INFINITY
        }
    }

    /// The figure as SVG text.
    pub fn to_svg(&self, path: &Path) -> Result<String> {
        self.check(path)?;
        // Layout measures text with the same font.
        register_font();
        let mut text = String::new();
        {
            let root = SVGBackend::with_string(&mut text, self.size()).into_drawing_area();
            self.draw(&root, path)?;
        }
        Ok(text)
    }

    /// The figure as PNG bytes (8-bit RGB).
    pub fn to_png(&self, path: &Path) -> Result<Vec<u8>> {
        self.check(path)?;
        register_font();
        let (w, h) = self.size();
        let mut rgb = vec![0u8; (w * h * 3) as usize];
        {
            let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
            self.draw(&root, path)?;
        }
        let mut out = Vec::new();
        {
            let mut enc = png::Encoder::new(&mut out, w, h);
            enc.set_color(png::ColorType::Rgb);
            enc.set_depth(png::BitDepth::Eight);
            let mut wr = enc.write_header().map_err(|x| draw_error(path, x))?;
            wr.write_image_data(&rgb).map_err(|x| draw_error(path, x))?;
        }
        Ok(out)
    }

    /// Draws the figure into `path`: PNG for `.png`, SVG for `.svg` (any other extension
    /// is an error), written atomically.
    pub fn save(&self, path: &Path) -> Result<()> {
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase);
        let bytes = match ext.as_deref() {
            Some("png") => self.to_png(path)?,
            Some("svg") => self.to_svg(path)?.into_bytes(),
            _ => {
                return Err(draw_error(
                    path,
                    "unknown picture format: the file name must end in .png or .svg",
                ))
            }
        };
        crate::io::write_atomic(path, |w| w.write_all(&bytes))
    }
}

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

    /// Parses CSV: a header line of names, then rows of numbers (empty cells are NaN);
    /// errors name the line and the column.
    pub fn parse_csv(text: &str, origin: &Path) -> Result<Self> {
        let err = |m: String| Error::Table {
            origin: Some(origin.display().to_string()),
            message: m,
        };
        let mut lines = text.lines().enumerate();
        let (_, header) = lines
            .next()
            .ok_or_else(|| err("empty file: no header line".into()))?;
        let names: Vec<String> = header.split(',').map(|s| s.trim().to_string()).collect();
        let mut cols = vec![Vec::new(); names.len()];
        for (i, line) in lines {
            if line.trim().is_empty() {
                continue;
            }
            let cells: Vec<&str> = line.split(',').collect();
            if cells.len() != names.len() {
                return Err(err(format!(
                    "line {}: {} cells, the header has {}",
                    i + 1,
                    cells.len(),
                    names.len()
                )));
            }
            for (j, c) in cells.iter().enumerate() {
                let c = c.trim();
                let v = if c.is_empty() {
                    f64::NAN
                } else {
                    c.parse().map_err(|_| {
                        err(format!(
                            "line {}, column {} ('{}'): {c:?} is not a number",
                            i + 1,
                            j + 1,
                            names[j]
                        ))
                    })?
                };
                cols[j].push(v);
            }
        }
        Ok(Columns(names.into_iter().zip(cols).collect()))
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
}

impl PlotInput {
    /// Reads `path` and tells its kind from its content.
    pub fn load(path: &Path) -> Result<Self> {
        let text = crate::io::read_text(path)?;
        let origin = Some(path.display().to_string());
        let first = text.lines().next().unwrap_or("").trim();
        if text.trim_start().starts_with('{') {
            let v: serde_json::Value = serde_json::from_str(&text).map_err(|e| Error::Table {
                origin: origin.clone(),
                message: format!("not valid JSON: {e}"),
            })?;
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
            return Err(Error::Table {
                origin,
                message: "JSON that is neither a pattern (\"format\": \"myostim-pattern\") nor a trajectory (\"columns\")".into(),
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
                "cannot tell what to plot: expected a trajectory (CSV starting with t_s, or JSON columns), a pattern (JSON), a pulse list (CSV: {}) or an OpenSim .sto/.mot",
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
        }
    }

    /// What kind of input it is (`trajectory`, `pattern`, `pulses`, `opensim`).
    pub fn kind(&self) -> &'static str {
        match self {
            PlotInput::Trajectory(_) => "trajectory",
            PlotInput::Pattern(_) => "pattern",
            PlotInput::Pulses(_) => "pulses",
            PlotInput::OpenSim(_) => "opensim",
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
    let mut panels = vec![Panel {
        y_label: "knee flexion (deg)".into(),
        series: angle,
    }];
    for (suffix, label) in [
        ("_force_N", "muscle force (N)"),
        ("_recruitment", "recruitment (0–1)"),
    ] {
        let s = pick(suffix);
        if !s.is_empty() {
            panels.push(Panel {
                y_label: label.into(),
                series: s,
            });
        }
    }
    Figure {
        title: title.into(),
        x_label: "time (s)".into(),
        panels,
    }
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
    Figure {
        title: title.into(),
        x_label: "time (s)".into(),
        panels: vec![
            Panel {
                y_label: "pulse width (µs)".into(),
                series: pw,
            },
            Panel {
                y_label: "amplitude (mA)".into(),
                series: amp,
            },
        ],
    }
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
    Figure {
        title: title.into(),
        x_label: "time (s)".into(),
        panels: vec![
            Panel {
                y_label: "phase width (µs)".into(),
                series: width,
            },
            Panel {
                y_label: "amplitude (mA)".into(),
                series: amp,
            },
        ],
    }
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
    Figure {
        title: title.into(),
        x_label: "time (s)".into(),
        panels: vec![Panel {
            y_label: unit.into(),
            series,
        }],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fig() -> Figure {
        Figure {
            title: "test".into(),
            x_label: "time (s)".into(),
            panels: vec![Panel {
                y_label: "y (1)".into(),
                series: vec![
                    Series::new("a", vec![0.0, 1.0, 2.0], vec![0.0, 1.0, 0.0], Style::Line),
                    Series::new("b", vec![0.0, 1.0, 2.0], vec![1.0, 0.0, 1.0], Style::Dashed),
                ],
            }],
        }
    }

    #[test]
    fn png_is_a_png_with_dark_pixels() {
        let png_bytes = fig().to_png(Path::new("t.png")).unwrap();
        assert_eq!(&png_bytes[..8], b"\x89PNG\r\n\x1a\n");
        let dec = png::Decoder::new(std::io::Cursor::new(&png_bytes));
        let mut r = dec.read_info().unwrap();
        let mut buf = vec![0; r.output_buffer_size()];
        let info = r.next_frame(&mut buf).unwrap();
        assert_eq!((info.width, info.height), fig().size());
        let px = &buf[..info.buffer_size()];
        // Not blank: text and axes are black-ish, lines coloured.
        let dark = px.chunks(3).filter(|p| p.iter().all(|&c| c < 80)).count();
        let blue = px
            .chunks(3)
            .filter(|p| p[0] < 60 && p[1] > 100 && p[2] > 160)
            .count();
        assert!(dark > 2000, "{dark} dark pixels");
        assert!(blue > 500, "{blue} blue pixels");
    }

    #[test]
    fn svg_has_text_and_paths() {
        let svg = fig().to_svg(Path::new("t.svg")).unwrap();
        assert!(svg.starts_with("<svg"));
        assert!(svg.contains("test\n</text>") && svg.contains("time (s)\n</text>"));
        assert!(svg.matches("<polyline").count() >= 2, "{svg}");
    }

    #[test]
    fn empty_or_unknown_is_an_error() {
        let mut f = fig();
        f.panels.clear();
        assert!(f.to_svg(Path::new("x.svg")).is_err());
        let e = fig().save(Path::new("x.jpg")).unwrap_err().to_string();
        assert!(e.contains(".png or .svg"), "{e}");
    }
}
