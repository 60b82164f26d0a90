//! `docs/SAFETY.md` states the conversion and tightening rule of every limit in a
//! table; this test holds that table to the core's field table
//! (`myostim_core::safety::fields`), so that the doc cannot drift from the code: every
//! field has exactly one row, with its key, core name, scale, stricter side and range.

use myostim_core::safety::fields::{Field, Stricter, CHANNEL_FIELDS, DEVICE_FIELDS};

/// The rows of the table under "### Reading a limits file" (cells trimmed).
fn rows() -> Vec<Vec<String>> {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../docs/SAFETY.md");
    let text = std::fs::read_to_string(path).expect("docs/SAFETY.md");
    let start = text
        .find("### Reading a limits file")
        .expect("the section on reading a limits file");
    text[start..]
        .lines()
        .skip_while(|l| !l.starts_with("| file key"))
        .skip(2)
        .take_while(|l| l.starts_with('|'))
        .map(|l| {
            l.trim_matches('|')
                .split('|')
                .map(|c| c.trim().to_string())
                .collect()
        })
        .collect()
}

fn check<L>(f: &Field<L>, rows: &[Vec<String>]) {
    let key = format!("`{}`", f.key);
    let found: Vec<_> = rows.iter().filter(|r| r[0] == key).collect();
    assert_eq!(
        found.len(),
        1,
        "{}: {} rows in docs/SAFETY.md",
        f.key,
        found.len()
    );
    let r = found[0];
    assert_eq!(r[1], format!("`{}`", f.name), "{}: core field", f.key);
    assert!(
        r[2].starts_with(&f.scale.to_string()),
        "{}: scale {} in the doc, {} in the code",
        f.key,
        r[2],
        f.scale
    );
    let side = match f.stricter {
        Stricter::Lower => "lower",
        Stricter::Higher => "higher",
    };
    assert!(r[3].starts_with(side), "{}: the doc says {}", f.key, r[3]);
    let range = format!("[{}, {}]", f.to_file(f.min), f.to_file(f.max));
    assert!(
        r[4].starts_with(&range),
        "{}: range {} in the doc, {range} in the code",
        f.key,
        r[4]
    );
}

#[test]
fn the_safety_docs_table_of_limits_is_the_codes() {
    let rows = rows();
    assert_eq!(rows.len(), DEVICE_FIELDS.len() + CHANNEL_FIELDS.len());
    for f in &DEVICE_FIELDS {
        check(f, &rows);
    }
    for f in &CHANNEL_FIELDS {
        check(f, &rows);
    }
}
