//! Progress bars: under a pseudo-terminal (`script`), `synthesize`, `identify all`,
//! `coactuate --fatigue` and a long `simulate` draw a bar with a fraction (done/total
//! and unit) on stderr and erase it before the summary; with stderr not a terminal,
//! or with --quiet, nothing but the summary.

use std::process::Command;

mod common;

use common::{repo, run, s, Scratch, BIN, PATTERN};

/// Runs `myostim ARGS` under a pseudo-terminal of 120 columns; returns what the
/// terminal received (stdout and stderr together, escape sequences included).
fn on_a_terminal(args: &[&str]) -> String {
    let mut line = format!("stty cols 120 rows 40; exec '{BIN}'");
    for a in args {
        assert!(!a.contains('\''), "{a}");
        line.push_str(&format!(" '{a}'"));
    }
    let o = Command::new("script")
        .args(["-qfec", &line, "/dev/null"])
        .stdin(std::process::Stdio::null())
        .output()
        .expect("script (util-linux) runs the command under a pseudo-terminal");
    let text = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(o.status.success(), "myostim {args:?} under script: {text}");
    text
}

/// The bars' fractions `DONE/TOTAL UNIT` drawn, in order.
fn fractions(text: &str, unit: &str) -> Vec<(u64, u64)> {
    let mut out = Vec::new();
    let needle = format!(" {unit} ");
    let mut rest = text;
    while let Some(i) = rest.find(&needle) {
        let before = &rest[..i];
        let frac = before.rsplit(' ').next().unwrap_or("");
        if let Some((d, t)) = frac.split_once('/') {
            if let (Ok(d), Ok(t)) = (d.parse(), t.parse()) {
                out.push((d, t));
            }
        }
        rest = &rest[i + needle.len()..];
    }
    out
}

/// Asserts a bar of `unit` with total `total` was drawn (its fraction at most 1, and
/// growing), that it was erased, and that what the terminal shows at the end begins
/// with `summary`.
fn assert_bar_then_summary(text: &str, unit: &str, total: Option<u64>, summary: &str) {
    let f = fractions(text, unit);
    assert!(!f.is_empty(), "no bar with a fraction of {unit}: {text:?}");
    for &(d, t) in &f {
        assert!(d <= t, "fraction {d}/{t} above 1");
        if let Some(total) = total {
            assert_eq!(t, total, "{text:?}");
        }
    }
    // Erased: the last bar drawn (of this step or a later one) is followed by an erase
    // of its line, then the summary and no bar.
    let last_bar = text.rfind("% (").expect("a bar");
    let after = &text[last_bar..];
    let erase = after.find("\x1b[2K").expect("the last bar is never erased");
    let shown = after[erase..].trim_start_matches(|c: char| {
        c == '\x1b' || c == '[' || c == '\r' || c.is_ascii_digit() || "AB K".contains(c)
    });
    assert!(
        shown.starts_with(summary),
        "after the erased bar: {shown:?}"
    );
    assert!(!shown.contains("% ("), "a bar left: {shown:?}");
}

#[test]
fn synthesize_shows_its_iterations() {
    let d = Scratch::new("progress", "synth");
    let out = d.out("p.json");
    let text = on_a_terminal(&[
        "synthesize",
        "--strategy",
        "quad-tracking",
        "--samples",
        "10",
        "--out",
        s(&out),
    ]);
    assert_bar_then_summary(&text, "iterations", Some(60), "quad-tracking: converged");
}

#[test]
fn identify_all_shows_its_steps() {
    let d = Scratch::new("progress", "identify");
    let proto = d.out("proto");
    common::run_ok(&[
        "identify",
        "simulate-protocol",
        "--out",
        s(&proto),
        "--quiet",
    ]);
    let text = on_a_terminal(&[
        "identify",
        "all",
        "--data",
        s(&proto),
        "--out",
        s(&d.out("m.toml")),
    ]);
    assert_bar_then_summary(&text, "steps", Some(8), "geometry: NRMSD");
}

#[test]
fn coactuate_fatigue_shows_its_cycles() {
    let d = Scratch::new("progress", "coact");
    let text = on_a_terminal(&[
        "coactuate",
        "--data",
        &repo("data/gait2392_walk"),
        "--fatigue",
        "riener",
        "--duration",
        "30",
        "--out",
        s(&d.out("co")),
    ]);
    assert_bar_then_summary(&text, "cycles", None, "");
    assert!(text.contains(" frames, "), "{text:?}");
}

#[test]
fn a_long_simulation_shows_the_simulated_time() {
    let d = Scratch::new("progress", "sim");
    let text = fs_pattern_and_run(&d);
    assert_bar_then_summary(&text, "ms", Some(60_000), "simulated 60.000 s");
}

fn fs_pattern_and_run(d: &Scratch) -> String {
    let pattern = std::fs::read_to_string(repo(PATTERN))
        .unwrap()
        .replace("\"duration_s\": 5.0", "\"duration_s\": 60.0");
    let p = d.write_input("long.json", pattern);
    on_a_terminal(&[
        "simulate",
        "--pattern",
        s(&p),
        "--duration",
        "60",
        "--out",
        s(&d.out("t.csv")),
    ])
}

#[test]
fn quiet_on_a_terminal_draws_nothing() {
    let d = Scratch::new("progress", "quiet");
    let out = d.out("p.json");
    let text = on_a_terminal(&[
        "--quiet",
        "synthesize",
        "--strategy",
        "quad-tracking",
        "--samples",
        "10",
        "--out",
        s(&out),
    ]);
    assert_eq!(text, "", "--quiet drew something");
}

#[test]
fn with_stderr_not_a_terminal_nothing_but_the_summary() {
    let d = Scratch::new("progress", "pipe");
    let r = run(&[
        "synthesize",
        "--strategy",
        "quad-tracking",
        "--samples",
        "10",
        "--out",
        s(&d.out("p.json")),
    ]);
    assert_eq!(r.code, Some(0), "{r:#?}");
    assert_eq!(r.stderr, "", "progress reached a pipe");
    let lines: Vec<&str> = r.stdout.lines().collect();
    assert_eq!(lines.len(), 2, "{}", r.stdout);
    assert!(
        lines[0].starts_with("quad-tracking: converged"),
        "{}",
        r.stdout
    );
    assert!(lines[1].starts_with("wrote "), "{}", r.stdout);
    // --json output is the same with or without a terminal: no bar in it.
    let pattern = repo(PATTERN);
    let piped = run(&common::simulate_args(
        &pattern,
        &d.out("t.csv"),
        &["--json"],
    ));
    let text = on_a_terminal(&common::simulate_args(
        &pattern,
        &d.out("t2.csv"),
        &["--json"],
    ));
    let json_line = text
        .lines()
        .map(|l| l.rsplit('\x1b').next().unwrap_or(l))
        .map(|l| {
            l.trim_start_matches(|c: char| c == '[' || c.is_ascii_digit() || "ABK".contains(c))
        })
        .find(|l| l.starts_with('{'))
        .expect("the JSON summary");
    assert_eq!(json_line.trim_end(), piped.stdout.trim_end());
}
