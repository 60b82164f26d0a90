//! The project's one CSV reader, and numeric tables with unit-carrying column names
//! (`t_s`, `mtu_length_m`, …) as the muscle and inversion commands read and write them.
//!
//! Form of every table the project reads ([`TextTable`]): optional `#` comment lines
//! and blank lines (ignored anywhere), one header line of distinct, non-empty names,
//! then rows of as many fields, separated by commas (fields trimmed). Every error is an
//! [`Error::Table`] that names the file, the line (1-based) and, for a field, the
//! column (1-based and by name) and the offending text. What differs between tables is
//! said by [`CsvRules`] (the column set) and by the reading of a field: text
//! ([`TextTable::text`]), a finite number ([`TextTable::number`]), or a number where an
//! empty field is no value ([`TextTable::value`]). [`CsvTable`] is a table of finite
//! numbers.

use std::io::Write;
use std::path::Path;

use crate::{Error, Result};

/// The rules of one kind of table beyond the common form.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct CsvRules<'a> {
    /// The columns the header must name, and those it may name besides (any other is
    /// an error: a misspelt unit must not be silently ignored); `None`: any names.
    pub columns: Option<(&'a [&'a str], &'a [&'a str])>,
    /// Column names in field errors quoted (`column 2 ('b_m')`) rather than bare
    /// (`column 2 (b_m)`), as the identification recordings' errors give them.
    pub quoted_names: bool,
}

/// A table read as text: the header's names and each data row's fields with its line.
#[derive(Debug, Clone, PartialEq)]
pub struct TextTable {
    /// Where it came from (a path), if known.
    pub origin: Option<String>,
    /// Column names in file order.
    pub names: Vec<String>,
    /// (line number, fields) per data row, in file order.
    pub rows: Vec<(usize, Vec<String>)>,
    quoted_names: bool,
}

fn table_err(origin: &Option<String>, message: String) -> Error {
    Error::Table {
        origin: origin.clone(),
        message,
    }
}

impl TextTable {
    /// Parses CSV text under `rules`; `origin` names it in errors.
    pub fn parse(text: &str, origin: Option<String>, rules: &CsvRules<'_>) -> Result<Self> {
        let mut names: Option<Vec<String>> = None;
        let mut rows = Vec::new();
        for (i, raw) in text.lines().enumerate() {
            let line_no = i + 1;
            let line = raw.trim();
            if line.is_empty() || line.starts_with('#') {
                continue;
            }
            let fields: Vec<String> = line.split(',').map(|f| f.trim().to_string()).collect();
            match &names {
                None => {
                    check_header(&fields, line_no, rules, &origin)?;
                    names = Some(fields);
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
                    rows.push((line_no, fields));
                }
            }
        }
        let names = names.ok_or_else(|| {
            table_err(
                &origin,
                "no header line (expected a line of column names)".into(),
            )
        })?;
        Ok(TextTable {
            origin,
            names,
            rows,
            quoted_names: rules.quoted_names,
        })
    }

    /// Reads and parses the file `path`.
    pub fn load(path: &Path, rules: &CsvRules<'_>) -> Result<Self> {
        let text = crate::io::read_text(path)?;
        Self::parse(&text, Some(path.display().to_string()), rules)
    }

    /// A table error naming this table.
    pub fn error(&self, message: String) -> Error {
        table_err(&self.origin, message)
    }

    /// The index of column `name`, or an error naming it and the columns present.
    pub fn column(&self, name: &str) -> Result<usize> {
        self.names.iter().position(|n| n == name).ok_or_else(|| {
            self.error(format!(
                "missing column '{name}' (columns: {})",
                self.names.join(", ")
            ))
        })
    }

    /// The field of data row `row` (0-based) in column `col`.
    pub fn text(&self, row: usize, col: usize) -> &str {
        &self.rows[row].1[col]
    }

    /// "line L, column C (name)" of a field.
    fn place(&self, row: usize, col: usize) -> String {
        let name = &self.names[col];
        let name = if self.quoted_names {
            format!("'{name}'")
        } else {
            name.clone()
        };
        format!("line {}, column {} ({name})", self.rows[row].0, col + 1)
    }

    /// The field as a finite number.
    pub fn number(&self, row: usize, col: usize) -> Result<f64> {
        let f = self.text(row, col);
        match f.parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(v),
            Ok(_) => Err(self.error(format!("{}: '{f}' is not finite", self.place(row, col)))),
            Err(_) => Err(self.error(format!("{}: '{f}' is not a number", self.place(row, col)))),
        }
    }

    /// The field as a number, NaN (no value) where it is empty.
    pub fn value(&self, row: usize, col: usize) -> Result<f64> {
        let f = self.text(row, col);
        if f.is_empty() {
            return Ok(f64::NAN);
        }
        f.parse::<f64>()
            .map_err(|_| self.error(format!("{}: '{f}' is not a number", self.place(row, col))))
    }

    /// Every column read by `read` (such as [`TextTable::number`]), column-major.
    pub fn columns(
        &self,
        read: impl Fn(&Self, usize, usize) -> Result<f64>,
    ) -> Result<Vec<Vec<f64>>> {
        let mut cols = vec![Vec::with_capacity(self.rows.len()); self.names.len()];
        for r in 0..self.rows.len() {
            for (c, col) in cols.iter_mut().enumerate() {
                col.push(read(self, r, c)?);
            }
        }
        Ok(cols)
    }
}

/// Distinct, non-empty names, and the column set of `rules`.
fn check_header(
    fields: &[String],
    line_no: usize,
    rules: &CsvRules<'_>,
    origin: &Option<String>,
) -> Result<()> {
    for (j, f) in fields.iter().enumerate() {
        if f.is_empty() {
            return Err(table_err(
                origin,
                format!("line {line_no}, column {}: empty column name", j + 1),
            ));
        }
        if fields[..j].contains(f) {
            return Err(table_err(
                origin,
                format!("line {line_no}, column {}: duplicate column '{f}'", j + 1),
            ));
        }
        if let Some((required, optional)) = rules.columns {
            if !required.contains(&f.as_str()) && !optional.contains(&f.as_str()) {
                let mut known: Vec<&str> = required.to_vec();
                known.extend_from_slice(optional);
                return Err(table_err(
                    origin,
                    format!(
                        "line {line_no}, column {}: unknown column '{f}' (expected {})",
                        j + 1,
                        known.join(", ")
                    ),
                ));
            }
        }
    }
    if let Some((required, _)) = rules.columns {
        if let Some(r) = required.iter().find(|r| !fields.iter().any(|n| n == *r)) {
            return Err(table_err(
                origin,
                format!(
                    "line {line_no}: missing column '{r}' (the header has {})",
                    fields.join(", ")
                ),
            ));
        }
    }
    Ok(())
}

/// A parsed table of finite numbers: column names and their values, column-major.
#[derive(Debug, Clone, PartialEq)]
pub struct CsvTable {
    /// Column names in file order.
    pub names: Vec<String>,
    /// One vector per column, all of the same length.
    pub columns: Vec<Vec<f64>>,
    /// Where it came from (a path), if known.
    pub origin: Option<String>,
}

impl CsvTable {
    /// Parses CSV text: every field a finite number.
    pub fn parse(text: &str, origin: Option<String>) -> Result<Self> {
        let t = TextTable::parse(text, origin, &CsvRules::default())?;
        Ok(CsvTable {
            columns: t.columns(TextTable::number)?,
            names: t.names,
            origin: t.origin,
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
