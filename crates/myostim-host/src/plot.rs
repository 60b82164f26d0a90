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

mod results;

pub use results::{
    coact_cycle_figure, coact_fatigue_figure, normalise_energies, normalised_energies,
    synthesis_comparison_figure, synthesis_figure, CoactCycle, CoactFatigue, SynthesisReport,
};

use crate::csvtable::{CsvRules, TextTable};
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

#[cfg(test)]
mod tests {
    use super::*;

    fn fig() -> Figure {
        Figure::stacked(
            "test",
            "time (s)",
            vec![Panel::lines(
                "y (1)",
                vec![
                    Series::new("a", vec![0.0, 1.0, 2.0], vec![0.0, 1.0, 0.0], Style::Line),
                    Series::new("b", vec![0.0, 1.0, 2.0], vec![1.0, 0.0, 1.0], Style::Dashed),
                ],
            )],
        )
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
        assert!(dark > 1000, "{dark} dark pixels");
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

    #[test]
    fn grid_rows_follow_columns_spans_and_breaks() {
        let p = |span: usize, new_row: bool| Panel {
            span,
            new_row,
            ..Panel::default()
        };
        let panels = [
            p(1, false),
            p(1, false),
            p(2, false),
            p(1, true),
            p(3, false),
        ];
        let rows = layout(&panels, 3);
        assert_eq!(
            rows,
            vec![
                vec![(0, 0, 1), (1, 1, 1)],
                vec![(2, 0, 2)],
                vec![(3, 0, 1)],
                vec![(4, 0, 3)]
            ]
        );
        // One column: stacked, spans clamped.
        assert_eq!(
            layout(&panels[..2], 1),
            vec![vec![(0, 0, 1)], vec![(1, 0, 1)]]
        );
    }

    #[test]
    fn a_gap_breaks_a_line() {
        let s = Series::new(
            "a",
            vec![0.0, 1.0, 2.0, 3.0, 4.0],
            vec![1.0, 2.0, f64::NAN, 3.0, 4.0],
            Style::Line,
        );
        assert_eq!(
            segments(&s),
            vec![vec![(0.0, 1.0), (1.0, 2.0)], vec![(3.0, 3.0), (4.0, 4.0)]]
        );
    }

    #[test]
    fn the_legend_goes_where_no_point_is() {
        // A rising line: the upper left and lower right corners are free; upper right
        // is taken.
        let x: Vec<f64> = (0..=100).map(f64::from).collect();
        let rising = Panel::lines(
            "y",
            vec![Series::new("a", x.clone(), x.clone(), Style::Line)],
        );
        let c = free_corner(&rising, (0.0, 100.0), (0.0, 100.0), (0.2, 0.2));
        assert!(matches!(c, Some(SeriesLabelPosition::UpperLeft)), "{c:?}");
        // Lines through every corner: none is free.
        let falling: Vec<f64> = x.iter().map(|v| 100.0 - v).collect();
        let both = Panel::lines(
            "y",
            vec![
                Series::new("a", x.clone(), x.clone(), Style::Line),
                Series::new("b", x.clone(), falling, Style::Line),
            ],
        );
        assert!(free_corner(&both, (0.0, 100.0), (0.0, 100.0), (0.2, 0.2)).is_none());
        // No free corner: the upper corner that needs less room is chosen, with just
        // that room. A line sinking from 100 (left) to 80 (right) and a flat one at 10
        // (in both lower corners): the box, 0.24 wide and 0.26 tall with its margins, must
        // clear 0.848 (the sinking line at x = 76) under the upper right corner, 1.0 under the
        // upper left.
        let sinking: Vec<f64> = x.iter().map(|v| 100.0 - 0.2 * v).collect();
        let two = Panel::lines(
            "y",
            vec![
                Series::new("a", x.clone(), sinking, Style::Line),
                Series::new("b", x.clone(), vec![10.0; x.len()], Style::Line),
            ],
        );
        assert!(free_corner(&two, (0.0, 100.0), (0.0, 100.0), (0.2, 0.2)).is_none());
        let (pos, room) = headroom(&two, (0.0, 100.0), (0.0, 100.0), (0.2, 0.2)).unwrap();
        assert_eq!(pos, SeriesLabelPosition::UpperRight);
        assert!((room - (0.848 / 0.74 - 1.0)).abs() < 1e-12, "{room}");
        // Too tall a box: no headroom helps.
        assert!(headroom(&two, (0.0, 100.0), (0.0, 100.0), (0.2, 0.85)).is_none());
    }

    #[test]
    fn ticks_and_short_numbers() {
        assert_eq!(tick(50.0), "50");
        assert_eq!(tick(0.25), "0.25");
        assert_eq!(tick(-1.5), "-1.5");
        assert_eq!(short(0.72188), "0.7219");
        assert_eq!(short(45.3312), "45.33");
        assert_eq!(short(0.0), "0");
        assert_eq!(short(1.5e-5), "1.500e-5");
    }

    #[test]
    fn bars_tables_and_keys_draw() {
        let mut f = Figure {
            title: "grid".into(),
            x_label: "time (s)".into(),
            panels: vec![
                Panel::table(
                    "t",
                    vec![vec!["a".into(), "b".into()], vec!["1".into(), "2".into()]],
                ),
                Panel {
                    y_label: "v (1)".into(),
                    bars: Some(Bars {
                        categories: vec!["first".into(), "second".into()],
                        groups: vec![
                            ("g1".into(), vec![0.5, 1.0]),
                            ("g2".into(), vec![0.25, 0.75]),
                        ],
                    }),
                    ..Default::default()
                },
                Panel::key("key", fig().panels[0].series.clone()),
            ],
            columns: 3,
        };
        let svg = f.to_svg(Path::new("g.svg")).unwrap();
        for text in ["first", "second", "g1", "0.75", "key"] {
            assert!(svg.contains(&format!("{text}\n</text>")), "{text}");
        }
        assert_eq!(f.size().0, 1200);
        f.panels[1].bars.as_mut().unwrap().groups[0].1.pop();
        let e = f.to_svg(Path::new("g.svg")).unwrap_err().to_string();
        assert!(e.contains("bars 'g1': 1 values, 2 categories"), "{e}");
    }
}
