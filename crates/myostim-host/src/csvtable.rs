//! Numeric CSV tables with unit-carrying column names (`t_s`, `mtu_length_m`, …), as
//! the muscle and inversion commands read and write them.
//!
//! Form: optional `#` comment lines, one header line of names, then rows of numbers
//! separated by commas (blank lines ignored). Every error is an [`Error::Table`] that
//! names the line (1-based), the column (1-based and by name) and the offending text.

use std::io::Write;
use std::path::Path;

use crate::{Error, Result};

/// A parsed table: column names and their values, column-major.
#[derive(Debug, Clone, PartialEq)]
pub struct CsvTable {
    /// Column names in file order.
    pub names: Vec<String>,
    /// One vector per column, all of the same length.
    pub columns: Vec<Vec<f64>>,
    /// Where it came from (a path), if known.
    pub origin: Option<String>,
}

fn table_err(origin: &Option<String>, message: String) -> Error {
    Error::Table {
        origin: origin.clone(),
        message,
    }
}

impl CsvTable {
    /// Parses CSV text.
    pub fn parse(text: &str, origin: Option<String>) -> Result<Self> {
        let mut names: Option<Vec<String>> = None;
        let mut columns: Vec<Vec<f64>> = Vec::new();
        for (i, raw) in text.lines().enumerate() {
            let line_no = i + 1;
            let line = raw.trim();
            if line.is_empty() || line.starts_with('#') {
                continue;
            }
            let fields: Vec<&str> = line.split(',').map(str::trim).collect();
            match &names {
                None => {
                    for (j, f) in fields.iter().enumerate() {
                        if f.is_empty() {
                            return Err(table_err(
                                &origin,
                                format!("line {line_no}, column {}: empty column name", j + 1),
                            ));
                        }
                        if fields[..j].contains(f) {
                            return Err(table_err(
                                &origin,
                                format!("line {line_no}, column {}: duplicate column '{f}'", j + 1),
                            ));
                        }
                    }
                    columns = vec![Vec::new(); fields.len()];
                    names = Some(fields.iter().map(|s| s.to_string()).collect());
                }
                Some(n) => {
                    if fields.len() != n.len() {
                        return Err(table_err(
                            &origin,
                            format!(
                                "line {line_no}: {} values, the header has {} columns",
                                fields.len(),
                                n.len()
                            ),
                        ));
                    }
                    for (j, (f, col)) in fields.iter().zip(columns.iter_mut()).enumerate() {
                        let v: f64 = f.parse().map_err(|_| {
                            table_err(
                                &origin,
                                format!(
                                    "line {line_no}, column {} ({}): '{f}' is not a number",
                                    j + 1,
                                    n[j]
                                ),
                            )
                        })?;
                        if !v.is_finite() {
                            return Err(table_err(
                                &origin,
                                format!(
                                    "line {line_no}, column {} ({}): '{f}' is not finite",
                                    j + 1,
                                    n[j]
                                ),
                            ));
                        }
                        col.push(v);
                    }
                }
            }
        }
        let names = names.ok_or_else(|| table_err(&origin, "no header line".into()))?;
        Ok(CsvTable {
            names,
            columns,
            origin,
        })
    }

    /// Reads and parses a CSV file.
    pub fn load(path: &Path) -> Result<Self> {
        let text = crate::io::read_text(path)?;
        Self::parse(&text, Some(path.display().to_string()))
    }

    /// Number of rows.
    pub fn rows(&self) -> usize {
        self.columns.first().map_or(0, Vec::len)
    }

    /// The column `name`, if present.
    pub fn get(&self, name: &str) -> Option<&[f64]> {
        self.names
            .iter()
            .position(|n| n == name)
            .and_then(|j| self.columns.get(j))
            .map(Vec::as_slice)
    }

    /// The column `name`, or an error naming it and the columns present.
    pub fn require(&self, name: &str) -> Result<&[f64]> {
        self.get(name).ok_or_else(|| {
            table_err(
                &self.origin,
                format!(
                    "missing column '{name}' (columns: {})",
                    self.names.join(", ")
                ),
            )
        })
    }

    /// The first of `names` present, with its name.
    pub fn first_of<'a>(&self, names: &[&'a str]) -> Result<(&'a str, &[f64])> {
        for n in names {
            if let Some(c) = self.get(n) {
                return Ok((n, c));
            }
        }
        Err(table_err(
            &self.origin,
            format!(
                "missing column: one of {} (columns: {})",
                names.join(", "),
                self.names.join(", ")
            ),
        ))
    }

    /// Checks that column `name` strictly increases; the error names the line of the
    /// first offending row (counting the header as line 1 and no comment lines).
    pub fn require_increasing(&self, name: &str) -> Result<&[f64]> {
        let c = self.require(name)?;
        if let Some(k) = c.windows(2).position(|w| w[1] <= w[0]) {
            return Err(table_err(
                &self.origin,
                format!(
                    "data row {}: {name} = {} is not after the previous row's {}",
                    k + 2,
                    c[k + 1],
                    c[k]
                ),
            ));
        }
        Ok(c)
    }

    /// The table's origin for error messages.
    pub fn origin(&self) -> Option<String> {
        self.origin.clone()
    }
}

/// Writes named columns as CSV: the header, then one row per index; numbers in the
/// shortest form that reads back to the same `f64`.
pub fn write_columns(w: &mut dyn Write, columns: &[(&str, &[f64])]) -> std::io::Result<()> {
    let names: Vec<&str> = columns.iter().map(|c| c.0).collect();
    writeln!(w, "{}", names.join(","))?;
    let n = columns.iter().map(|c| c.1.len()).min().unwrap_or(0);
    let mut line = String::new();
    for i in 0..n {
        line.clear();
        for (j, (_, col)) in columns.iter().enumerate() {
            if j > 0 {
                line.push(',');
            }
            line.push_str(&format!("{:?}", col[i]));
        }
        writeln!(w, "{line}")?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn errors_name_line_and_column() {
        let e = CsvTable::parse("# c\nt_s,x_m\n0,1\n0.1,abc\n", None).unwrap_err();
        assert_eq!(
            e.to_string(),
            "table: line 4, column 2 (x_m): 'abc' is not a number"
        );
        let e = CsvTable::parse("t_s,x_m\n0,1,2\n", Some("f.csv".into())).unwrap_err();
        assert_eq!(
            e.to_string(),
            "table f.csv: line 2: 3 values, the header has 2 columns"
        );
        let e = CsvTable::parse("t_s,t_s\n", None).unwrap_err();
        assert!(e.to_string().contains("duplicate column 't_s'"));
        let e = CsvTable::parse("t_s\n0\nNaN\n", None).unwrap_err();
        assert!(e
            .to_string()
            .contains("line 3, column 1 (t_s): 'NaN' is not finite"));
        let t = CsvTable::parse("t_s,x_m\n0,1\n0,2\n", None).unwrap();
        let e = t.require_increasing("t_s").unwrap_err();
        assert!(e.to_string().contains("data row 2: t_s = 0"), "{e}");
        assert!(t
            .require("y")
            .unwrap_err()
            .to_string()
            .contains("missing column 'y'"));
    }

    #[test]
    fn round_trip() {
        let mut out = Vec::new();
        write_columns(&mut out, &[("t_s", &[0.0, 0.1]), ("f_N", &[1.5, 1e-17])]).unwrap();
        let t = CsvTable::parse(std::str::from_utf8(&out).unwrap(), None).unwrap();
        assert_eq!(t.names, ["t_s", "f_N"]);
        assert_eq!(t.get("f_N").unwrap(), &[1.5, 1e-17]);
    }
}
