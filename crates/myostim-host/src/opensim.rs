//! OpenSim storage files: `.sto` (results such as inverse-dynamics moments, activations)
//! and `.mot` (motions: coordinates over time). Both have the same text layout, the one
//! OpenSim's `Storage` class and its `STOFileAdapter` write:
//!
//! ```text
//! Inverse Dynamics Generalized Forces      <- the table's name (optional)
//! version=1
//! nRows=3
//! nColumns=3
//! inDegrees=no
//! endheader
//! time→knee_angle_r_moment→ankle_angle_r_moment
//!       0.50000000→     -1.25000000→      0.25000000
//! ...
//! ```
//!
//! (`→` stands for a tab.)
//!
//! Header lines up to `endheader` are the name (a line without `=`, first), `key=value`
//! pairs and free description lines; then one line of tab-separated column labels
//! (the first is `time`, in s), then one line per row of tab-separated numbers (spaces
//! around a number are ignored, as OpenSim pads its fixed-width numbers; NaN and ±∞,
//! in any spelling, are refused with the line and the column). `inDegrees`
//! says whether rotational coordinates are in degrees (`yes`) or radians (`no`); the
//! other columns carry the units of the quantity they name (N·m for moments, N for
//! forces, 0–1 for activations). The old SIMM keys `datarows`/`datacolumns` are read as
//! `nRows`/`nColumns`.
//!
//! [`StoTable::write`] writes name, `version`, `nRows`, `nColumns`, `inDegrees`, the
//! other pairs and description lines in their order, `endheader`, labels and rows (each
//! number in its shortest round-trip form), so a table read from a file it wrote is
//! written back byte for byte.

use std::io::Write;
use std::path::Path;

use crate::{Error, Result};

/// One OpenSim storage table: header, labels and columns.
#[derive(Debug, Clone, PartialEq)]
pub struct StoTable {
    /// The table's name (the first header line when it has no `=`), e.g.
    /// `Inverse Dynamics Generalized Forces`.
    pub name: Option<String>,
    /// The file format version (`version=`; OpenSim writes 1).
    pub version: u32,
    /// Whether rotational coordinates are in degrees (`inDegrees=yes`) or radians (`no`).
    pub in_degrees: bool,
    /// Other `key=value` header pairs, in file order (e.g. `DataType=double`,
    /// `OpenSimVersion=4.6`).
    pub metadata: Vec<(String, String)>,
    /// Header lines that are neither the name nor `key=value` (descriptions), in order.
    pub description: Vec<String>,
    /// Column labels; the first is `time` (s).
    pub labels: Vec<String>,
    /// The columns, one per label, each with one value per row.
    pub columns: Vec<Vec<f64>>,
}

fn table_error(origin: Option<&Path>, message: String) -> Error {
    Error::Table {
        origin: origin.map(|p| p.display().to_string()),
        message,
    }
}

impl StoTable {
    /// A table from labels (the first must be `time`) and columns of equal length, time
    /// strictly increasing and finite; `inDegrees` as given, no metadata.
    pub fn new(
        name: Option<String>,
        in_degrees: bool,
        labels: Vec<String>,
        columns: Vec<Vec<f64>>,
    ) -> Result<Self> {
        let t = StoTable {
            name,
            version: 1,
            in_degrees,
            metadata: Vec::new(),
            description: Vec::new(),
            labels,
            columns,
        };
        t.validate(None)?;
        Ok(t)
    }

    /// The number of rows.
    pub fn n_rows(&self) -> usize {
        self.columns.first().map_or(0, Vec::len)
    }

    /// The time column (s).
    pub fn time(&self) -> &[f64] {
        self.columns.first().map_or(&[], |c| c.as_slice())
    }

    /// The column labelled `label`, if any.
    pub fn column(&self, label: &str) -> Option<&[f64]> {
        self.labels
            .iter()
            .position(|l| l == label)
            .map(|i| self.columns[i].as_slice())
    }

    /// The value of a `key=value` header pair other than the ones with fields.
    pub fn meta(&self, key: &str) -> Option<&str> {
        self.metadata
            .iter()
            .find(|(k, _)| k == key)
            .map(|(_, v)| v.as_str())
    }

    fn validate(&self, origin: Option<&Path>) -> Result<()> {
        let err = |m: String| table_error(origin, m);
        if self.labels.first().map(String::as_str) != Some("time") {
            return Err(err(format!(
                "the first column must be 'time', found {:?}",
                self.labels.first().map(String::as_str).unwrap_or("")
            )));
        }
        if self.labels.len() != self.columns.len() {
            return Err(err(format!(
                "{} labels but {} columns",
                self.labels.len(),
                self.columns.len()
            )));
        }
        for (i, l) in self.labels.iter().enumerate() {
            if l.is_empty() || l.contains(['\t', '\n', '\r']) {
                return Err(err(format!(
                    "column {}: label {l:?} is empty or has a tab or line break",
                    i + 1
                )));
            }
            if self.labels[..i].contains(l) {
                return Err(err(format!("column {}: label '{l}' appears twice", i + 1)));
            }
        }
        let n = self.n_rows();
        for (l, c) in self.labels.iter().zip(&self.columns) {
            if c.len() != n {
                return Err(err(format!(
                    "column '{l}' has {} values, 'time' has {n}",
                    c.len()
                )));
            }
        }
        let t = self.time();
        for (i, w) in t.windows(2).enumerate() {
            // NaN fails too: `partial_cmp` is not `Greater`.
            if w[1].partial_cmp(&w[0]) != Some(std::cmp::Ordering::Greater) {
                return Err(err(format!(
                    "row {}: time {} s does not follow {} s (time must increase)",
                    i + 2,
                    w[1],
                    w[0]
                )));
            }
        }
        if let Some(i) = t.iter().position(|x| !x.is_finite()) {
            return Err(err(format!("row {}: time {} is not finite", i + 1, t[i])));
        }
        for (k, v) in &self.metadata {
            if k.is_empty() || k.contains(['=', '\n', '\r']) || v.contains(['\n', '\r']) {
                return Err(err(format!("header pair {k:?}={v:?} cannot be written")));
            }
        }
        Ok(())
    }

    /// Parses the text of a `.sto` or `.mot` file; errors name the line (1-based) and
    /// the column. `origin` (the path) goes into error messages.
    pub fn parse(text: &str, origin: Option<&Path>) -> Result<Self> {
        let err = |m: String| table_error(origin, m);
        let mut lines = text.lines().enumerate().map(|(i, l)| (i + 1, l));
        let mut name = None;
        let mut version = 1u32;
        let mut in_degrees = None;
        let mut n_rows: Option<(usize, usize)> = None; // (value, line)
        let mut n_cols: Option<(usize, usize)> = None;
        let mut metadata = Vec::new();
        let mut description = Vec::new();
        let mut ended = false;
        let mut first = true;
        for (ln, raw) in lines.by_ref() {
            let line = raw.trim_end_matches('\r');
            if line.trim() == "endheader" {
                ended = true;
                break;
            }
            let is_first = std::mem::replace(&mut first, false);
            match line.split_once('=') {
                Some((k, v)) => {
                    let (k, v) = (k.trim(), v.trim());
                    let count = |v: &str| -> Result<usize> {
                        v.parse::<usize>().map_err(|_| {
                            err(format!("line {ln}: {k}={v}: expected a whole number"))
                        })
                    };
                    match k {
                        "version" => {
                            version = v.parse().map_err(|_| {
                                err(format!("line {ln}: version={v}: expected a whole number"))
                            })?
                        }
                        "nRows" | "datarows" => n_rows = Some((count(v)?, ln)),
                        "nColumns" | "datacolumns" => n_cols = Some((count(v)?, ln)),
                        "inDegrees" => {
                            in_degrees = Some(match v {
                                "yes" | "Yes" | "YES" => true,
                                "no" | "No" | "NO" => false,
                                _ => {
                                    return Err(err(format!(
                                        "line {ln}: inDegrees={v}: expected yes or no"
                                    )))
                                }
                            })
                        }
                        _ => metadata.push((k.to_string(), v.to_string())),
                    }
                }
                None if is_first => name = Some(line.to_string()),
                None => description.push(line.to_string()),
            }
        }
        if !ended {
            return Err(err(
                "no 'endheader' line: not an OpenSim .sto/.mot file".into()
            ));
        }
        let (label_ln, label_line) = lines
            .by_ref()
            .find(|(_, l)| !l.trim().is_empty())
            .ok_or_else(|| err("no column labels after 'endheader'".into()))?;
        let labels: Vec<String> = label_line
            .trim_end_matches('\r')
            .split('\t')
            .map(|s| s.trim().to_string())
            .collect();
        let mut columns = vec![Vec::new(); labels.len()];
        for (ln, raw) in lines {
            let line = raw.trim_end_matches('\r');
            if line.trim().is_empty() {
                continue;
            }
            let fields: Vec<&str> = line.split('\t').collect();
            if fields.len() != labels.len() {
                return Err(err(format!(
                    "line {ln}: {} values, the labels on line {label_ln} name {} columns",
                    fields.len(),
                    labels.len()
                )));
            }
            for (j, f) in fields.iter().enumerate() {
                let x: f64 = f.trim().parse().map_err(|_| {
                    err(format!(
                        "line {ln}, column {} ('{}'): {:?} is not a number",
                        j + 1,
                        labels[j],
                        f.trim()
                    ))
                })?;
                if !x.is_finite() {
                    return Err(err(format!(
                        "line {ln}, column {} ('{}'): {:?} is not a finite number",
                        j + 1,
                        labels[j],
                        f.trim()
                    )));
                }
                columns[j].push(x);
            }
        }
        let n = columns.first().map_or(0, Vec::len);
        if let Some((r, ln)) = n_rows {
            if r != n {
                return Err(err(format!(
                    "line {ln}: nRows={r}, but the file has {n} rows"
                )));
            }
        }
        if let Some((c, ln)) = n_cols {
            if c != labels.len() {
                return Err(err(format!(
                    "line {ln}: nColumns={c}, but line {label_ln} has {} labels",
                    labels.len()
                )));
            }
        }
        let t = StoTable {
            name,
            version,
            in_degrees: in_degrees.unwrap_or(false),
            metadata,
            description,
            labels,
            columns,
        };
        t.validate(origin)?;
        Ok(t)
    }

    /// Reads a `.sto` or `.mot` file.
    pub fn load(path: &Path) -> Result<Self> {
        let text = crate::io::read_text(path)?;
        Self::parse(&text, Some(path))
    }

    /// Writes the table in OpenSim's layout (see the module's documentation).
    pub fn write(&self, w: &mut dyn Write) -> std::io::Result<()> {
        if let Some(n) = &self.name {
            writeln!(w, "{n}")?;
        }
        writeln!(w, "version={}", self.version)?;
        writeln!(w, "nRows={}", self.n_rows())?;
        writeln!(w, "nColumns={}", self.labels.len())?;
        writeln!(
            w,
            "inDegrees={}",
            if self.in_degrees { "yes" } else { "no" }
        )?;
        for (k, v) in &self.metadata {
            writeln!(w, "{k}={v}")?;
        }
        for d in &self.description {
            writeln!(w, "{d}")?;
        }
        writeln!(w, "endheader")?;
        writeln!(w, "{}", self.labels.join("\t"))?;
        for i in 0..self.n_rows() {
            for (j, c) in self.columns.iter().enumerate() {
                if j > 0 {
                    w.write_all(b"\t")?;
                }
                write!(w, "{}", c[i])?;
            }
            w.write_all(b"\n")?;
        }
        Ok(())
    }

    /// Writes the table to `path` atomically, after checking that it can be read back
    /// (labels, lengths, increasing time).
    pub fn save(&self, path: &Path) -> Result<()> {
        let mut o = crate::io::Outputs::new();
        self.save_to(&mut o, path)?;
        o.commit()
    }

    /// [`StoTable::save`] as one of several outputs, put in place by `outputs.commit()`.
    pub fn save_to(&self, outputs: &mut crate::io::Outputs, path: &Path) -> Result<()> {
        self.validate(Some(path))?;
        if self.name.as_deref().is_some_and(|n| n.contains('=')) {
            return Err(table_error(
                Some(path),
                "the table's name cannot contain '='".into(),
            ));
        }
        outputs.file(path, |w| self.write(w))
    }

    /// The table as text (what [`StoTable::write`] writes).
    pub fn to_text(&self) -> String {
        let mut v = Vec::new();
        // Writing to a Vec cannot fail.
        let _ = self.write(&mut v);
        String::from_utf8_lossy(&v).into_owned()
    }
}

impl crate::simulate::Trajectory {
    /// The trajectory as an OpenSim motion (`.mot`): `time` (s), `knee_angle_r` (knee
    /// flexion in degrees, `inDegrees=yes`; OpenSim's gait models count flexion as
    /// negative `knee_angle_r`, so the sign is flipped), and every other column of
    /// [`Self::columns`] under its unit-carrying name.
    pub fn to_opensim(&self) -> Result<StoTable> {
        let mut labels = vec!["time".to_string(), "knee_angle_r".to_string()];
        let mut columns = vec![
            self.t_s.clone(),
            self.knee_flexion_deg.iter().map(|a| -a).collect(),
        ];
        for (name, c) in self.columns().into_iter().skip(1) {
            labels.push(name);
            columns.push(c.to_vec());
        }
        StoTable::new(
            Some("myostim knee simulation".into()),
            true,
            labels,
            columns,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SAMPLE: &str = "Inverse Dynamics Generalized Forces\nversion=1\nnRows=3\nnColumns=3\ninDegrees=no\nendheader\ntime\tknee_angle_r_moment\tankle_angle_r_moment\n      0.50000000\t     -1.25000000\t      0.25000000\n      0.51000000\t     -1.50000000\t      0.50000000\n      0.52000000\t      2.00000000\t      0.75000000\n";

    #[test]
    fn reads_opensim_layout() {
        let t = StoTable::parse(SAMPLE, None).unwrap();
        assert_eq!(
            t.name.as_deref(),
            Some("Inverse Dynamics Generalized Forces")
        );
        assert!(!t.in_degrees);
        assert_eq!(t.n_rows(), 3);
        assert_eq!(t.time(), &[0.5, 0.51, 0.52]);
        assert_eq!(
            t.column("knee_angle_r_moment").unwrap(),
            &[-1.25, -1.5, 2.0]
        );
        assert_eq!(
            t.column("ankle_angle_r_moment").unwrap(),
            &[0.25, 0.5, 0.75]
        );
    }

    /// Written by OpenSim 4.6 (testdata/opensim/README.md).
    const OPENSIM_ID: &str = include_str!("../testdata/opensim/knee_swing_id.sto");
    const OPENSIM_MOT: &str = include_str!("../testdata/opensim/knee_swing.mot");

    #[test]
    fn reads_opensim_inverse_dynamics() {
        let t = StoTable::parse(OPENSIM_ID, None).unwrap();
        assert_eq!(
            t.name.as_deref(),
            Some("Inverse Dynamics Generalized Forces")
        );
        assert_eq!((t.version, t.in_degrees), (1, false));
        assert_eq!(t.labels, ["time", "knee_angle_moment"]);
        assert_eq!(t.n_rows(), 101);
        assert!(t.metadata.is_empty() && t.description.is_empty());
        // The analytic moment of the model OpenSim ran: τ = (Izz + m r²) θ̈ + m g r sin θ
        // with θ = 45° + 30° sin(2π t). OpenSim differentiates a spline of θ, so away
        // from the ends it agrees to 0.01 N·m (2.4e-3 seen), at t = 0.25 s to 1e-3.
        let (m, r, izz, g) = (4.0, 0.4, 0.1, 9.80665);
        let moment = t.column("knee_angle_moment").unwrap();
        for (&time, &tau) in t.time().iter().zip(moment) {
            let w = 2.0 * std::f64::consts::PI;
            let theta = (45.0 + 30.0 * (w * time).sin()).to_radians();
            let acc = -(30.0f64.to_radians()) * w * w * (w * time).sin();
            let expected = (izz + m * r * r) * acc + m * g * r * theta.sin();
            if (0.05..=0.95).contains(&time) {
                assert!(
                    (tau - expected).abs() < 0.01,
                    "t = {time}: {tau} vs {expected}"
                );
            }
            if (time - 0.25).abs() < 1e-12 {
                assert!((tau - expected).abs() < 1e-3, "{tau} vs {expected}");
            }
        }
    }

    #[test]
    fn reads_opensim_4_motion() {
        let t = StoTable::parse(OPENSIM_MOT, None).unwrap();
        assert_eq!(t.name, None);
        assert_eq!(t.version, 3);
        assert!(t.in_degrees);
        assert_eq!(t.meta("name"), Some("knee_swing"));
        assert_eq!(t.meta("DataType"), Some("double"));
        assert_eq!(t.labels, ["time", "knee_angle"]);
        assert_eq!(t.n_rows(), 101);
        let a = t.column("knee_angle").unwrap();
        for (&time, &deg) in t.time().iter().zip(a) {
            let expected = 45.0 + 30.0 * (2.0 * std::f64::consts::PI * time).sin();
            assert!((deg - expected).abs() < 1e-12, "t = {time}: {deg}");
        }
        // Written back in the Storage layout and read again: the same table.
        let again = StoTable::parse(&t.to_text(), None).unwrap();
        assert_eq!(again, t);
    }

    #[test]
    fn round_trip_is_identical() {
        let t = StoTable::new(
            Some("activations".into()),
            true,
            vec!["time".into(), "a".into(), "b".into()],
            vec![
                vec![0.0, 0.1, 0.2],
                vec![1.0 / 3.0, -2.5e-12, 7.0],
                vec![f64::MAX, 0.0, -0.0],
            ],
        )
        .unwrap();
        let text = t.to_text();
        let back = StoTable::parse(&text, None).unwrap();
        assert_eq!(back.to_text(), text);
        assert_eq!(back, t);
        assert!(text.starts_with(
            "activations\nversion=1\nnRows=3\nnColumns=3\ninDegrees=yes\nendheader\ntime\ta\tb\n"
        ));
    }

    #[test]
    fn errors_name_line_and_column() {
        let bad = SAMPLE.replace("-1.50000000", "x1.5");
        let e = StoTable::parse(&bad, None).unwrap_err().to_string();
        assert!(
            e.contains("line 9, column 2 ('knee_angle_r_moment')"),
            "{e}"
        );
        let bad = SAMPLE.replace("nRows=3", "nRows=4");
        let e = StoTable::parse(&bad, None).unwrap_err().to_string();
        assert!(
            e.contains("line 3: nRows=4, but the file has 3 rows"),
            "{e}"
        );
        let e = StoTable::parse("time\t a\n0\t1\n", None)
            .unwrap_err()
            .to_string();
        assert!(e.contains("endheader"), "{e}");
        let bad = SAMPLE.replace("0.51000000\t     -1.50000000\t", "0.51000000\t");
        let e = StoTable::parse(&bad, None).unwrap_err().to_string();
        assert!(e.contains("line 9: 2 values"), "{e}");
        let bad = SAMPLE.replace("0.52000000", "0.50000000");
        let e = StoTable::parse(&bad, None).unwrap_err().to_string();
        assert!(e.contains("row 3: time 0.5 s does not follow"), "{e}");
    }

    #[test]
    fn refuses_nan_and_infinity_with_line_and_column() {
        for bad_value in ["NaN", "nan", "inf", "-inf", "infinity", "1e999"] {
            let bad = SAMPLE.replace("-1.50000000", bad_value);
            let e = StoTable::parse(&bad, Some(Path::new("id.sto")))
                .unwrap_err()
                .to_string();
            assert!(e.contains("id.sto"), "{bad_value}: {e}");
            assert!(
                e.contains("line 9, column 2 ('knee_angle_r_moment')")
                    && e.contains("is not a finite number"),
                "{bad_value}: {e}"
            );
        }
    }
}
