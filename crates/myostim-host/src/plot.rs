//! Pictures of myostim's results, in pure Rust (plotters): PNG or SVG, chosen by the
//! output file's extension, written atomically.
//!
//! The API is small: a [`Figure`] is a title, an x axis and [`Panel`]s in a grid (one
//! column: stacked), panels with the same x label sharing its range; a panel holds
//! [`Series`] (solid, dashed, step or point styles; a non-finite value breaks the line),
//! grouped [`Bars`], a table of text or a key (the legend of series drawn beside it);
//! [`Figure::save`] draws it. The inputs the CLI knows ([`PlotInput`]) each have a ready
//! figure:
//!
//! * a trajectory (CSV or JSON from `simulate`): knee flexion (with its reference when
//!   a `reference_knee_flexion_deg` column is present), muscle forces, recruitment;
//! * a pattern (JSON): pulse width and amplitude per muscle over time;
//! * a supervised pulse list (CSV from `pattern supervise`): each pulse's phase width and
//!   amplitude per channel;
//! * an OpenSim `.sto`/`.mot` table: every column over time;
//! * a synthesis report (JSON from `synthesize --report`, with its `series`): the
//!   criteria, the knee angle against its reference, R_co(t), the muscles' torques and
//!   pulse widths (paper 1 Figs. 3 and 5); several reports side by side (Fig. 5);
//! * a co-actuation output directory (`coactuate --out`): each joint's moment shared
//!   between muscles and orthosis, each muscle's activation and FES profile over the
//!   gait cycle (paper 3 Figs. 3–5); of a fatigue run, the orthosis share and the mean
//!   activation and ψ per cycle, first and last cycles' torques, and each muscle's FES
//!   profile at four moments of the run (Figs. 6–7).
//!
//! Text in PNG files is drawn with DejaVu Sans, embedded in the library (its licence is
//! in `assets/fonts/`), so no system font is needed; SVG files carry text as `<text>`
//! (laid out with the same font's metrics).

use std::path::Path;
use std::sync::Once;

use plotters::chart::{MeshStyle, SeriesAnno};
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::drawing::DrawingAreaErrorKind;
use plotters::prelude::*;

mod inputs;
mod results;

pub use inputs::*;

pub use results::{
    coact_cycle_figure, coact_fatigue_figure, normalise_energies, normalised_energies,
    synthesis_comparison_figure, synthesis_figure, CoactCycle, CoactFatigue, SynthesisReport,
};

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
    /// The label whose colour it takes (`None`: its own), so that e.g. the first and
    /// the last cycle of the same quantity share a colour and differ in style.
    pub colour_of: Option<String>,
}

impl Series {
    /// A series.
    pub fn new(label: impl Into<String>, x: Vec<f64>, y: Vec<f64>, style: Style) -> Self {
        Series {
            label: label.into(),
            x,
            y,
            style,
            colour_of: None,
        }
    }

    /// With the colour of the series labelled `label`.
    pub fn coloured_as(mut self, label: impl Into<String>) -> Self {
        self.colour_of = Some(label.into());
        self
    }

    fn colour_label(&self) -> &str {
        self.colour_of.as_deref().unwrap_or(&self.label)
    }
}

/// Grouped bars: one group of bars per category, one bar per named set of values.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Bars {
    /// The categories along the x axis (`E_art (normalised)`).
    pub categories: Vec<String>,
    /// The sets (legend text, one value per category, in the panel's y unit); each
    /// bar is labelled with its value.
    pub groups: Vec<(String, Vec<f64>)>,
}

/// One panel: a y axis and its series, or grouped bars, or a table of text.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Panel {
    /// The panel's own title, above it (e.g. a muscle's name); empty: none.
    pub title: String,
    /// The x axis' label, with its unit; `None`: the figure's.
    pub x_label: Option<String>,
    /// The y axis' label, with its unit (`knee flexion (deg)`).
    pub y_label: String,
    /// The series, drawn in order (colours from a fixed palette, one per label across
    /// the figure).
    pub series: Vec<Series>,
    /// Grouped bars instead of series.
    pub bars: Option<Bars>,
    /// A table of text instead of a chart: rows of cells, the first row the header.
    pub table: Vec<Vec<String>>,
    /// Start a new row of the figure's grid with this panel.
    pub new_row: bool,
    /// How many grid cells it spans (0 or 1: one).
    pub span: usize,
    /// Draw no legend (e.g. the second and later of panels that share one).
    pub no_legend: bool,
    /// Draw only the series' legend (their colours and styles with their labels), no
    /// axes: a key for the panels beside it.
    pub legend_only: bool,
    /// Values the y axis must show (e.g. 0 and 1 for a rate in 0–1), whatever the data.
    pub y_include: Vec<f64>,
}

impl Panel {
    /// A chart of `series` with `y_label`.
    pub fn lines(y_label: impl Into<String>, series: Vec<Series>) -> Self {
        Panel {
            y_label: y_label.into(),
            series,
            ..Default::default()
        }
    }

    /// A table (first row the header).
    pub fn table(title: impl Into<String>, rows: Vec<Vec<String>>) -> Self {
        Panel {
            title: title.into(),
            table: rows,
            ..Default::default()
        }
    }

    /// With a y axis that shows at least `values`.
    pub fn including(mut self, values: &[f64]) -> Self {
        self.y_include = values.to_vec();
        self
    }

    /// With a title above it.
    pub fn titled(mut self, title: impl Into<String>) -> Self {
        self.title = title.into();
        self
    }

    /// A key: the legend of `series` alone, for the panels beside it.
    pub fn key(title: impl Into<String>, series: Vec<Series>) -> Self {
        Panel {
            title: title.into(),
            series,
            legend_only: true,
            ..Default::default()
        }
    }

    fn has_content(&self) -> bool {
        !self.series.is_empty() || self.bars.is_some() || !self.table.is_empty()
    }

    fn height(&self) -> u32 {
        if self.table.is_empty() {
            260
        } else {
            let title = if self.title.is_empty() { 0 } else { 30 };
            30 + title + 26 * self.table.len() as u32
        }
    }
}

/// A figure: panels in a grid (one column unless `columns` says more), sharing an x
/// axis per x label.
#[derive(Debug, Clone, PartialEq)]
pub struct Figure {
    /// The title.
    pub title: String,
    /// The x axis' label, with its unit (`time (s)`).
    pub x_label: String,
    /// The panels, row by row.
    pub panels: Vec<Panel>,
    /// Grid columns (0 or 1: panels stacked).
    pub columns: usize,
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

/// A number as a short text: 4 significant digits, no exponent for usual sizes.
pub fn short(x: f64) -> String {
    if !x.is_finite() {
        return "–".into();
    }
    let a = x.abs();
    if a == 0.0 {
        "0".into()
    } else if !(1e-3..1e5).contains(&a) {
        format!("{x:.3e}")
    } else {
        let digits = (3 - a.log10().floor() as i32).clamp(0, 6) as usize;
        format!("{x:.digits$}")
    }
}

/// An axis tick: whole numbers without decimals, others with as few as tell them apart
/// (ticks are round numbers).
fn tick(x: f64) -> String {
    if x == x.round() && x.abs() < 1e9 {
        format!("{x:.0}")
    } else {
        let t = format!("{x:.4}");
        t.trim_end_matches('0').to_string()
    }
}

/// The grid: rows of (panel index, first cell, cells spanned).
fn layout(panels: &[Panel], columns: usize) -> Vec<Vec<(usize, usize, usize)>> {
    let columns = columns.max(1);
    let mut rows: Vec<Vec<(usize, usize, usize)>> = Vec::new();
    let mut used = columns;
    for (i, p) in panels.iter().enumerate() {
        let span = p.span.clamp(1, columns);
        if p.new_row || used + span > columns {
            rows.push(Vec::new());
            used = 0;
        }
        if let Some(r) = rows.last_mut() {
            r.push((i, used, span));
        }
        used += span;
    }
    rows
}

type DrawResult<DB> = std::result::Result<
    (),
    plotters::drawing::DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>,
>;

impl Figure {
    /// A figure of stacked panels.
    pub fn stacked(
        title: impl Into<String>,
        x_label: impl Into<String>,
        panels: Vec<Panel>,
    ) -> Self {
        Self::grid(title, x_label, panels, 1)
    }

    /// A figure of panels in a grid of `columns` cells per row.
    pub fn grid(
        title: impl Into<String>,
        x_label: impl Into<String>,
        panels: Vec<Panel>,
        columns: usize,
    ) -> Self {
        Figure {
            title: title.into(),
            x_label: x_label.into(),
            panels,
            columns,
        }
    }

    fn rows(&self) -> Vec<Vec<(usize, usize, usize)>> {
        layout(&self.panels, self.columns)
    }

    /// Pixel size: 1000 wide for one column (330 per column and at least 1200 for
    /// more), 260 per row of charts (less for a row of tables) plus 60 for the title.
    pub fn size(&self) -> (u32, u32) {
        let cols = self.columns.max(1) as u32;
        let w = if cols == 1 {
            1000
        } else {
            (330 * cols).max(1200)
        };
        let h: u32 = self
            .rows()
            .iter()
            .map(|r| {
                r.iter()
                    .map(|&(i, _, _)| self.panels[i].height())
                    .max()
                    .unwrap_or(0)
            })
            .sum();
        (w, 60 + h.max(260))
    }

    fn check(&self, path: &Path) -> Result<()> {
        if self.panels.iter().all(|p| !p.has_content()) {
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
            if let Some(b) = &p.bars {
                for (g, v) in &b.groups {
                    if v.len() != b.categories.len() {
                        return Err(draw_error(
                            path,
                            format!(
                                "bars '{g}': {} values, {} categories",
                                v.len(),
                                b.categories.len()
                            ),
                        ));
                    }
                }
            }
        }
        Ok(())
    }

    fn x_label_of<'a>(&'a self, p: &'a Panel) -> &'a str {
        p.x_label.as_deref().unwrap_or(&self.x_label)
    }

    /// The x range of the charts with x label `label`: shared, so that stacked panels
    /// line up; time axes start at 0 rather than in the padding before it.
    fn x_range(&self, label: &str) -> (f64, f64) {
        let xs = || {
            self.panels
                .iter()
                .filter(|p| p.bars.is_none() && !p.legend_only && self.x_label_of(p) == label)
                .flat_map(|p| p.series.iter().flat_map(|s| s.x.iter().copied()))
        };
        let raw = range(xs()).unwrap_or((0.0, 1.0));
        let (lo, hi) = padded(raw);
        (if raw.0 >= 0.0 { lo.max(0.0) } else { lo }, hi)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, path: &Path) -> Result<()> {
        let e = |x: plotters::drawing::DrawingAreaErrorKind<DB::ErrorType>| draw_error(path, x);
        root.fill(&WHITE).map_err(e)?;
        let (top, mut body) = root.split_vertically(50);
        top.titled(&self.title, (FAMILY, 24).into_font())
            .map_err(e)?;
        // One colour per label across the panels, so a muscle keeps its colour.
        let mut labels: Vec<&str> = Vec::new();
        for p in &self.panels {
            let names = p.series.iter().map(|s| s.colour_label()).chain(
                p.bars
                    .iter()
                    .flat_map(|b| b.groups.iter().map(|g| g.0.as_str())),
            );
            for l in names {
                if !labels.contains(&l) {
                    labels.push(l);
                }
            }
        }
        let colour = |label: &str| {
            let k = labels.iter().position(|l| *l == label).unwrap_or(0);
            PALETTE[k % PALETTE.len()]
        };
        let columns = self.columns.max(1) as u32;
        let (width, _) = self.size();
        let cell = width / columns;
        for row in self.rows() {
            let h = row
                .iter()
                .map(|&(i, _, _)| self.panels[i].height())
                .max()
                .unwrap_or(0);
            let (this, rest) = body.split_vertically(h);
            body = rest;
            for (i, first, span) in row {
                let x0 = first as u32 * cell;
                let x1 = if first + span >= columns as usize {
                    width
                } else {
                    x0 + span as u32 * cell
                };
                let area = this.clone().shrink((x0, 0), (x1 - x0, h));
                let p = &self.panels[i];
                let area = if p.title.is_empty() {
                    area
                } else {
                    // Some room between the panel above's x label and this title.
                    area.margin(10, 0, 0, 0)
                        .titled(&p.title, (FAMILY, 18).into_font())
                        .map_err(e)?
                };
                if p.legend_only {
                    draw_key(&area, &p.series, &colour).map_err(e)?;
                } else if !p.table.is_empty() {
                    draw_table(&area, &p.table).map_err(e)?;
                } else if let Some(b) = &p.bars {
                    draw_bars(&area, p, b, &colour).map_err(e)?;
                } else if !p.series.is_empty() {
                    let label = self.x_label_of(p);
                    draw_lines(&area, p, label, self.x_range(label), &colour).map_err(e)?;
                }
            }
        }
        root.present().map_err(e)?;
        Ok(())
    }

    /// The figure with every text ([`crate::text::printable`]): no control or
    /// bidirectional-override character of a title, label or cell reaches a picture
    /// (in SVG most of them are not even allowed).
    fn printable(&self) -> Figure {
        let p = |s: &String| crate::text::printable(s).into_owned();
        Figure {
            title: p(&self.title),
            x_label: p(&self.x_label),
            columns: self.columns,
            panels: self
                .panels
                .iter()
                .map(|q| Panel {
                    title: p(&q.title),
                    x_label: q.x_label.as_ref().map(p),
                    y_label: p(&q.y_label),
                    series: q
                        .series
                        .iter()
                        .map(|s| Series {
                            label: p(&s.label),
                            colour_of: s.colour_of.as_ref().map(p),
                            ..s.clone()
                        })
                        .collect(),
                    bars: q.bars.as_ref().map(|b| Bars {
                        categories: b.categories.iter().map(p).collect(),
                        groups: b.groups.iter().map(|(n, v)| (p(n), v.clone())).collect(),
                    }),
                    table: q
                        .table
                        .iter()
                        .map(|row| row.iter().map(p).collect())
                        .collect(),
                    ..q.clone()
                })
                .collect(),
        }
    }

    /// The figure as SVG text.
    pub fn to_svg(&self, path: &Path) -> Result<String> {
        let fig = self.printable();
        let this = &fig;
        this.check(path)?;
        // Layout measures text with the same font.
        register_font();
        let mut text = String::new();
        {
            let root = SVGBackend::with_string(&mut text, this.size()).into_drawing_area();
            this.draw(&root, path)?;
        }
        Ok(text)
    }

    /// The figure as PNG bytes (8-bit RGB).
    pub fn to_png(&self, path: &Path) -> Result<Vec<u8>> {
        let fig = self.printable();
        let this = &fig;
        this.check(path)?;
        register_font();
        let (w, h) = this.size();
        let mut rgb = vec![0u8; (w * h * 3) as usize];
        {
            let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
            this.draw(&root, path)?;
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
        let mut o = crate::io::Outputs::new();
        self.save_to(&mut o, path)?;
        o.commit()
    }

    /// [`Figure::save`] as one of several outputs, put in place by `outputs.commit()`.
    pub fn save_to(&self, outputs: &mut crate::io::Outputs, path: &Path) -> Result<()> {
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
        outputs.file(path, |w| w.write_all(&bytes))
    }
}

/// The pieces of a line between non-finite values (a gap, e.g. an unsolved frame,
/// breaks the line rather than being bridged).
fn segments(s: &Series) -> Vec<Vec<(f64, f64)>> {
    let mut out = vec![Vec::new()];
    for (x, y) in s.x.iter().zip(&s.y) {
        if x.is_finite() && y.is_finite() {
            if let Some(last) = out.last_mut() {
                last.push((*x, *y));
            }
        } else if out.last().is_some_and(|l| !l.is_empty()) {
            out.push(Vec::new());
        }
    }
    out.retain(|l| !l.is_empty());
    out
}

fn draw_lines<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    panel: &Panel,
    x_label: &str,
    x_range: (f64, f64),
    colour: &dyn Fn(&str) -> RGBColor,
) -> DrawResult<DB> {
    let data = panel
        .series
        .iter()
        .flat_map(|s| s.y.iter().copied())
        .chain(panel.y_include.iter().copied());
    let (lo, hi) = padded(range(data).unwrap_or((0.0, 1.0)));
    // Room above the data for the legend: its rows (about 22 px each) out of the plot's
    // height, so that the legend box does not cover the data.
    let rows = if panel.no_legend {
        0
    } else {
        panel.series.len() as u32
    };
    let plot_px = f64::from(area.dim_in_pixel().1.saturating_sub(60).max(60));
    let legend_px = if rows > 0 {
        f64::from(22 * rows + 16)
    } else {
        0.0
    };
    // A corner where the legend box covers no point needs no room; else the upper right
    // corner, above the data.
    let chars = panel
        .series
        .iter()
        .map(|s| s.label.chars().count())
        .max()
        .unwrap_or(0) as f64;
    let plot_w = f64::from(area.dim_in_pixel().0.saturating_sub(110).max(60));
    let box_w = (chars * 8.5 + 50.0) / plot_w;
    let box_h = legend_px / plot_px;
    let corner = if rows == 0 {
        Some(SeriesLabelPosition::UpperRight)
    } else {
        free_corner(panel, x_range, (lo, hi), (box_w, box_h))
    };
    // No free corner: raise the y axis' top just enough for the box to clear the data
    // under an upper corner (the one that needs less), at most by the legend's share.
    let (corner, room) = match corner {
        Some(c) => (c, 0.0),
        None => headroom(panel, x_range, (lo, hi), (box_w, box_h))
            .map(|(c, r)| {
                (
                    c,
                    r.min(legend_px / (plot_px - legend_px).max(0.3 * plot_px)),
                )
            })
            .unwrap_or((
                SeriesLabelPosition::UpperRight,
                legend_px / (plot_px - legend_px).max(0.3 * plot_px),
            )),
    };
    let y_range = (lo, hi + (hi - lo) * room);
    let mut chart = chart_on(area, x_range.0..x_range.1, y_range.0..y_range.1)?;
    mesh(&mut chart)
        .x_labels(if area.dim_in_pixel().0 < 500 { 5 } else { 10 })
        .y_labels(6)
        .x_label_formatter(&|x| tick(*x))
        .y_label_formatter(&|y| tick(*y))
        .x_desc(x_label)
        .y_desc(&panel.y_label)
        .draw()?;
    for s in &panel.series {
        let c = colour(s.colour_label());
        let stroke = c.stroke_width(2);
        let mut first = true;
        let mut add_legend = |anno: &mut SeriesAnno<'_, DB>| {
            if std::mem::take(&mut first) {
                let dashed = s.style == Style::Dashed;
                anno.label(s.label.clone()).legend(move |(x, y)| {
                    if dashed {
                        PathElement::new(vec![(x, y), (x + 8, y)], c.stroke_width(3))
                    } else {
                        PathElement::new(vec![(x, y), (x + 22, y)], c.stroke_width(3))
                    }
                });
            }
        };
        if s.style == Style::Points {
            let pts: Vec<(f64, f64)> = segments(s).into_iter().flatten().collect();
            let anno = chart.draw_series(pts.into_iter().map(|p| Circle::new(p, 3, c.filled())))?;
            add_legend(anno);
            continue;
        }
        for pts in segments(s) {
            let anno = match s.style {
                Style::Dashed => chart.draw_series(DashedLineSeries::new(pts, 8, 6, stroke))?,
                Style::Step => {
                    let mut stepped = Vec::with_capacity(2 * pts.len());
                    for w in pts.windows(2) {
                        stepped.push(w[0]);
                        stepped.push((w[1].0, w[0].1));
                    }
                    if let Some(l) = pts.last() {
                        stepped.push(*l);
                    }
                    chart.draw_series(LineSeries::new(stepped, stroke))?
                }
                _ => chart.draw_series(LineSeries::new(pts, stroke))?,
            };
            add_legend(anno);
        }
    }
    if !panel.no_legend {
        draw_legend(&mut chart, corner)?;
    }
    Ok(())
}

type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// A chart on `area` with the panels' margins and axis label areas.
fn chart_on<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    x: std::ops::Range<f64>,
    y: std::ops::Range<f64>,
) -> std::result::Result<Chart<'_, DB>, DrawingAreaErrorKind<DB::ErrorType>> {
    ChartBuilder::on(area)
        .margin_left(10)
        .margin_right(25)
        .margin_top(8)
        .x_label_area_size(45)
        .y_label_area_size(75)
        .build_cartesian_2d(x, y)
}

/// The chart's grid and axes in the panels' style (faint major lines, no minor ones,
/// the figure's font); the caller adds its ticks and labels, then draws.
fn mesh<'a, 'b, DB: DrawingBackend>(
    chart: &'b mut Chart<'a, DB>,
) -> MeshStyle<'a, 'b, RangedCoordf64, RangedCoordf64, DB> {
    let mut m = chart.configure_mesh();
    m.light_line_style(WHITE.mix(0.0))
        .bold_line_style(BLACK.mix(0.12))
        .label_style((FAMILY, 15))
        .axis_desc_style((FAMILY, 17));
    m
}

/// The chart's legend at `corner`.
fn draw_legend<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    corner: SeriesLabelPosition,
) -> DrawResult<DB> {
    chart
        .configure_series_labels()
        .position(corner)
        .label_font((FAMILY, 15))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.4))
        .draw()
}

/// The corner of the plot (upper right, upper left, lower right, lower left) where a
/// legend box of `size` (fractions of the plot's width and height, plus a margin)
/// covers no point of the panel; `None` if every corner does.
fn free_corner(
    panel: &Panel,
    (x0, x1): (f64, f64),
    (y0, y1): (f64, f64),
    (w, h): (f64, f64),
) -> Option<SeriesLabelPosition> {
    if w >= 0.9 || h >= 0.9 {
        return None;
    }
    let (w, h) = (w + 0.04, h + 0.06);
    let (dx, dy) = (x1 - x0, y1 - y0);
    let corners = [
        (SeriesLabelPosition::UpperRight, 1.0 - w, 1.0, 1.0 - h, 1.0),
        (SeriesLabelPosition::UpperLeft, 0.0, w, 1.0 - h, 1.0),
        (SeriesLabelPosition::LowerRight, 1.0 - w, 1.0, 0.0, h),
        (SeriesLabelPosition::LowerLeft, 0.0, w, 0.0, h),
    ];
    corners.into_iter().find_map(|(pos, fx0, fx1, fy0, fy1)| {
        let inside = panel.series.iter().any(|s| {
            // Lines between points cross the box too: test points densely enough by
            // also testing midpoints of neighbouring points.
            let pts =
                s.x.iter()
                    .zip(&s.y)
                    .map(|(x, y)| ((x - x0) / dx, (y - y0) / dy));
            let mut prev: Option<(f64, f64)> = None;
            pts.into_iter().any(|(u, v)| {
                let hit = |u: f64, v: f64| u >= fx0 && u <= fx1 && v >= fy0 && v <= fy1;
                let mid = prev.is_some_and(|(pu, pv)| hit(0.5 * (u + pu), 0.5 * (v + pv)));
                prev = Some((u, v));
                hit(u, v) || mid
            })
        });
        (!inside).then_some(pos)
    })
}

/// For a legend box of `size` (as in [`free_corner`]) in the upper right or upper left
/// corner: the corner needing the least extra y range (a fraction of `y1 − y0`) for the
/// box to sit above every point under it, with that fraction; `None` if the box is too
/// large for any headroom to help.
fn headroom(
    panel: &Panel,
    (x0, x1): (f64, f64),
    (y0, y1): (f64, f64),
    (w, h): (f64, f64),
) -> Option<(SeriesLabelPosition, f64)> {
    let (w, h) = (w + 0.04, h + 0.06);
    if w >= 0.9 || h >= 0.9 {
        return None;
    }
    let (dx, dy) = (x1 - x0, y1 - y0);
    [
        (SeriesLabelPosition::UpperRight, 1.0 - w, 1.0),
        (SeriesLabelPosition::UpperLeft, 0.0, w),
    ]
    .into_iter()
    .map(|(pos, fx0, fx1)| {
        // The highest point (normalised) under the box's x span, midpoints included.
        let top = panel
            .series
            .iter()
            .flat_map(|s| {
                let pts: Vec<(f64, f64)> =
                    s.x.iter()
                        .zip(&s.y)
                        .filter(|(x, y)| x.is_finite() && y.is_finite())
                        .map(|(x, y)| ((x - x0) / dx, (y - y0) / dy))
                        .collect();
                let mids: Vec<(f64, f64)> = pts
                    .windows(2)
                    .map(|p| (0.5 * (p[0].0 + p[1].0), 0.5 * (p[0].1 + p[1].1)))
                    .collect();
                pts.into_iter().chain(mids)
            })
            .filter(|(u, _)| *u >= fx0 && *u <= fx1)
            .map(|(_, v)| v)
            .fold(0.0f64, f64::max);
        // The range r (in units of y1 − y0) with top / r ≤ 1 − h.
        (pos, (top / (1.0 - h) - 1.0).max(0.0))
    })
    .min_by(|a, b| a.1.total_cmp(&b.1))
}

fn draw_bars<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    panel: &Panel,
    bars: &Bars,
    colour: &dyn Fn(&str) -> RGBColor,
) -> DrawResult<DB> {
    let n = bars.categories.len().max(1);
    let hi =
        range(bars.groups.iter().flat_map(|g| g.1.iter().copied())).map_or(1.0, |r| r.1.max(0.0));
    let hi = if hi > 0.0 { hi } else { 1.0 };
    let legend_room = 1.3 + 0.2 * bars.groups.len() as f64;
    let mut chart = chart_on(area, 0.0..n as f64, 0.0..hi * legend_room)?;
    let cats = bars.categories.clone();
    let name_of = move |x: &f64| {
        let k = x.floor();
        if (x - k - 0.5).abs() < 1e-6 && k >= 0.0 {
            cats.get(k as usize).cloned().unwrap_or_default()
        } else {
            String::new()
        }
    };
    mesh(&mut chart)
        .disable_x_mesh()
        .x_labels(2 * n + 1)
        .x_label_formatter(&name_of)
        .y_labels(6)
        .y_label_formatter(&|y| tick(*y))
        .y_desc(&panel.y_label)
        .draw()?;
    let g = bars.groups.len().max(1) as f64;
    let w = 0.8 / g;
    for (k, (name, values)) in bars.groups.iter().enumerate() {
        let c = colour(name);
        let rects: Vec<_> = values
            .iter()
            .enumerate()
            .filter(|(_, v)| v.is_finite())
            .map(|(i, &v)| {
                let x0 = i as f64 + 0.1 + k as f64 * w;
                Rectangle::new([(x0, 0.0), (x0 + w * 0.92, v.max(0.0))], c.filled())
            })
            .collect();
        chart
            .draw_series(rects)?
            .label(name.clone())
            .legend(move |(x, y)| Rectangle::new([(x, y - 6), (x + 16, y + 6)], c.filled()));
        let font = (FAMILY, 12).into_font().color(&BLACK);
        let texts: Vec<_> = values
            .iter()
            .enumerate()
            .filter(|(_, v)| v.is_finite())
            .map(|(i, &v)| {
                let x = i as f64 + 0.1 + (k as f64 + 0.46) * w;
                Text::new(
                    format!("{v:.2}"),
                    (x, v.max(0.0)),
                    font.clone().pos(plotters::style::text_anchor::Pos::new(
                        plotters::style::text_anchor::HPos::Center,
                        plotters::style::text_anchor::VPos::Bottom,
                    )),
                )
            })
            .collect();
        chart.draw_series(texts)?;
    }
    draw_legend(&mut chart, SeriesLabelPosition::UpperRight)
}

fn draw_key<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    series: &[Series],
    colour: &dyn Fn(&str) -> RGBColor,
) -> DrawResult<DB> {
    let font: TextStyle = (FAMILY, 16).into_font().into();
    for (i, s) in series.iter().enumerate() {
        let y = 20 + 28 * i as i32;
        let c = colour(s.colour_label());
        let (x0, x1) = (30, 70);
        match s.style {
            Style::Dashed => {
                for k in 0..3 {
                    let a = x0 + 15 * k;
                    area.draw(&PathElement::new(
                        vec![(a, y), (a + 9, y)],
                        c.stroke_width(3),
                    ))?;
                }
            }
            Style::Points => area.draw(&Circle::new((50, y), 4, c.filled()))?,
            _ => area.draw(&PathElement::new(vec![(x0, y), (x1, y)], c.stroke_width(3)))?,
        }
        area.draw_text(&s.label, &font, (x1 + 14, y - 9))?;
    }
    Ok(())
}

fn draw_table<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    rows: &[Vec<String>],
) -> DrawResult<DB> {
    let body: TextStyle = (FAMILY, 16).into_font().into();
    let ncol = rows.iter().map(|r| r.len()).max().unwrap_or(0);
    let mut widths = vec![0u32; ncol];
    for r in rows {
        for (j, c) in r.iter().enumerate() {
            let (w, _) = area.estimate_text_size(c, &body)?;
            widths[j] = widths[j].max(w);
        }
    }
    let gap = 28;
    let (aw, _) = area.dim_in_pixel();
    let total: u32 = widths.iter().sum::<u32>() + gap * ncol.saturating_sub(1) as u32;
    let left = (aw.saturating_sub(total) / 2).max(10) as i32;
    for (i, r) in rows.iter().enumerate() {
        let y = 12 + 26 * i as i32;
        let mut x = left;
        for (j, c) in r.iter().enumerate() {
            // Numbers right-aligned in their column, text (the first column) left.
            let (w, _) = area.estimate_text_size(c, &body)?;
            let at = if j == 0 {
                x
            } else {
                x + widths[j] as i32 - w as i32
            };
            let colour = if i == 0 {
                BLACK.mix(0.6)
            } else {
                BLACK.mix(1.0)
            };
            area.draw_text(c, &body.color(&colour), (at, y))?;
            x += (widths[j] + gap) as i32;
        }
        if i == 0 {
            let yl = y + 22;
            area.draw(&PathElement::new(
                vec![(left, yl), (left + total as i32, yl)],
                BLACK.mix(0.4),
            ))?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests;
