//! The protocol's recordings: one CSV file per trial, unit-carrying headers.
//!
//! A file is a header line of column names followed by one row per sample; lines that
//! start with `#` are comments. Every column a trial needs must be present, and a
//! column the trial does not know is an error (a misspelt unit must not be silently
//! ignored). Each error names the file, the line and the column.

use std::io::Write;
use std::path::Path;

use crate::csvtable::{CsvRules, TextTable};
use crate::{Error, Result};

/// One table read from a CSV file: named columns of finite numbers.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Table {
    /// Column names in file order.
    pub names: Vec<String>,
    /// The columns, in the same order.
    pub columns: Vec<Vec<f64>>,
}

impl Table {
    /// The column named `name`.
    pub fn col(&self, name: &str) -> Option<&[f64]> {
        self.names
            .iter()
            .position(|n| n == name)
            .map(|i| self.columns[i].as_slice())
    }

    /// Number of rows.
    pub fn rows(&self) -> usize {
        self.columns.first().map_or(0, Vec::len)
    }

    /// Parses CSV text ([`crate::csvtable::TextTable`]: every field a finite number).
    /// `required` columns must all be there; `optional` ones may be; any other column
    /// is an error.
    pub fn parse(text: &str, required: &[&str], optional: &[&str]) -> Result<Table> {
        let rules = CsvRules {
            columns: Some((required, optional)),
            quoted_names: true,
        };
        let t = TextTable::parse(text, None, &rules)?;
        if t.rows.is_empty() {
            return Err(t.error("no data rows after the header".into()));
        }
        Ok(Table {
            columns: t.columns(TextTable::number)?,
            names: t.names,
        })
    }

    /// Reads and parses a file; errors name it.
    pub fn load(path: &Path, required: &[&str], optional: &[&str]) -> Result<Table> {
        let text = crate::io::read_text(path)?;
        Table::parse(&text, required, optional).map_err(|e| e.with_origin(path))
    }

    /// Writes the table as CSV (shortest round-trip decimals), atomically.
    pub fn save(&self, path: &Path) -> Result<()> {
        crate::io::write_atomic(path, |w| self.write(w))
    }

    /// Writes the table as CSV.
    pub fn write(&self, w: &mut dyn Write) -> std::io::Result<()> {
        writeln!(w, "{}", self.names.join(","))?;
        for i in 0..self.rows() {
            let row: Vec<String> = self.columns.iter().map(|c| format!("{}", c[i])).collect();
            writeln!(w, "{}", row.join(","))?;
        }
        Ok(())
    }
}

/// A check on a column's values, reported as a table error naming line and column.
pub(crate) fn check_column(
    table: &Table,
    name: &str,
    ok: impl Fn(f64) -> bool,
    what: &str,
    origin: &Path,
) -> Result<()> {
    let c = table.names.iter().position(|n| n == name).unwrap_or(0);
    if let Some(col) = table.col(name) {
        for (i, &v) in col.iter().enumerate() {
            if !ok(v) {
                return Err(Error::Table {
                    origin: Some(origin.display().to_string()),
                    message: format!(
                        "data row {} (counting from 1 after the header), column {} ('{name}'): {v} {what}",
                        i + 1,
                        c + 1
                    ),
                });
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn errors_name_line_and_column() {
        let e = Table::parse("a_s,b_m\n1,2\n3,x\n", &["a_s", "b_m"], &[])
            .unwrap_err()
            .to_string();
        assert!(e.contains("line 3, column 2 ('b_m'): 'x'"), "{e}");
        let e = Table::parse("a_s,c\n1,2\n", &["a_s"], &[])
            .unwrap_err()
            .to_string();
        assert!(e.contains("unknown column 'c'"), "{e}");
        let e = Table::parse("a_s\n1\n", &["a_s", "b_m"], &[])
            .unwrap_err()
            .to_string();
        assert!(e.contains("missing column 'b_m'"), "{e}");
        let e = Table::parse("a_s,b_m\n1\n", &["a_s", "b_m"], &[])
            .unwrap_err()
            .to_string();
        assert!(e.contains("line 2: 1 values"), "{e}");
        let t = Table::parse("# c\na_s,b_m\n1,2\n\n3,4.5\n", &["a_s", "b_m"], &[]).unwrap();
        assert_eq!(t.col("b_m").unwrap(), &[2.0, 4.5]);
    }
}
