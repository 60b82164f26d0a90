//! Integration tests of the binary's recordings and pictures: `--record` on `simulate`
//! and `pattern supervise`, `record info`, `plot`, `simulate --format mot`; exit codes,
//! messages, and that a failed run leaves no file.

use std::fs;
use std::path::{Path, PathBuf};
use std::process::Command;

const BIN: &str = env!("CARGO_BIN_EXE_myostim");
const ROOT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/..");

fn repo(p: &str) -> String {
    format!("{ROOT}/{p}")
}

/// A scratch directory per test, removed when dropped.
struct Scratch(PathBuf);

impl Scratch {
    fn new(test: &str) -> Self {
        let root = std::env::temp_dir().join(format!("myostim-rec-{}-{test}", std::process::id()));
        let _ = fs::remove_dir_all(&root);
        fs::create_dir_all(&root).unwrap();
        Scratch(root)
    }
    fn path(&self, name: &str) -> PathBuf {
        self.0.join(name)
    }
    fn entries(&self) -> Vec<String> {
        let mut v: Vec<String> = fs::read_dir(&self.0)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = fs::remove_dir_all(&self.0);
    }
}

struct Run {
    code: Option<i32>,
    stdout: String,
    stderr: String,
}

fn run(args: &[&str]) -> Run {
    let o = Command::new(BIN).args(args).output().unwrap();
    Run {
        code: o.status.code(),
        stdout: String::from_utf8_lossy(&o.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&o.stderr).into_owned(),
    }
}

fn ok(args: &[&str]) -> Run {
    let r = run(args);
    assert_eq!(r.code, Some(0), "{args:?}: {}", r.stderr);
    assert!(
        r.stderr.is_empty(),
        "{args:?} wrote to stderr: {}",
        r.stderr
    );
    r
}

/// Fails with exit code 1, an `Error:` message holding every needle, and no panic.
fn fails(args: &[&str], needles: &[&str]) -> Run {
    let r = run(args);
    assert_eq!(r.code, Some(1), "{args:?}: {} {}", r.stdout, r.stderr);
    assert!(r.stderr.starts_with("Error: "), "{}", r.stderr);
    assert!(!r.stderr.contains("panicked"), "{}", r.stderr);
    for n in needles {
        assert!(r.stderr.contains(n), "{args:?}: {n:?} not in {}", r.stderr);
    }
    r
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn json(text: &str) -> serde_json::Value {
    serde_json::from_str(text).unwrap()
}

const PATTERN: &str = "examples/patterns/quadriceps_ramp_20hz.json";

fn simulate(dir: &Scratch, extra: &[&str]) -> (PathBuf, PathBuf) {
    let (out, rec) = (dir.path("t.csv"), dir.path("t.mcap"));
    let pattern = repo(PATTERN);
    let mut args = vec![
        "simulate",
        "--pattern",
        &pattern,
        "--duration",
        "5",
        "--out",
        s(&out),
        "--record",
        s(&rec),
    ];
    args.extend_from_slice(extra);
    ok(&args);
    (out, rec)
}

#[test]
fn simulate_records_knee_and_muscle_channels() {
    let d = Scratch::new("sim");
    let (_, rec) = simulate(&d, &["--quiet"]);
    let info = json(&ok(&["record", "info", s(&rec), "--json"]).stdout);
    assert_eq!(info["messages"], 3 * 5001);
    assert_eq!(info["metadata"]["command"], "simulate");
    let ch = info["channels"].as_array().unwrap();
    let topics: Vec<&str> = ch.iter().map(|c| c["topic"].as_str().unwrap()).collect();
    assert_eq!(
        topics,
        [
            "/knee/state",
            "/muscle/quadriceps/state",
            "/muscle/hamstrings/state"
        ]
    );
    for c in ch {
        assert_eq!(c["messages"], 5001);
        assert_eq!(
            (c["start_s"].as_f64(), c["end_s"].as_f64()),
            (Some(0.0), Some(5.0))
        );
        assert_eq!(c["schema_encoding"], "jsonschema");
        assert_eq!(c["message_encoding"], "json");
    }
    assert_eq!(
        ch[0]["fields"],
        serde_json::json!(["t_s", "knee_flexion_deg", "knee_velocity_deg_s"])
    );
    let text = ok(&["record", "info", s(&rec)]).stdout;
    assert!(text.contains("3 channels, 15003 messages"), "{text}");
    assert!(
        text.contains("/muscle/quadriceps/state")
            && text.contains("myostim.MuscleState (jsonschema)")
    );
    assert!(text.contains("log times: nanoseconds since the start of the run"));
    // The bytes start with the MCAP magic and end with it (a finished file).
    let bytes = fs::read(&rec).unwrap();
    assert!(bytes.starts_with(b"\x89MCAP0\r\n") && bytes.ends_with(b"\x89MCAP0\r\n"));
}

#[test]
fn supervise_records_pulses_and_events() {
    let d = Scratch::new("sup");
    let rec = d.path("s.mcap");
    let g = repo("tests/golden/supervise");
    let r = ok(&[
        "pattern",
        "supervise",
        &format!("{g}/clamped_triplets.json"),
        "--limits",
        &format!("{g}/clamped_triplets.limits.toml"),
        "--out",
        s(&d.path("p.csv")),
        "--record",
        s(&rec),
        "--json",
    ]);
    let summary = json(&r.stdout);
    let info = json(&ok(&["record", "info", s(&rec), "--json"]).stdout);
    let ch = info["channels"].as_array().unwrap();
    assert_eq!(ch[0]["topic"], "/stim/pulses");
    assert_eq!(ch[0]["messages"], summary["pulses"]);
    assert_eq!(ch[1]["topic"], "/safety/events");
    assert_eq!(ch[1]["messages"], summary["events"]);
    // As many as the golden lists hold (one header line each).
    let rows = |f: &str| {
        (fs::read_to_string(format!("{g}/{f}"))
            .unwrap()
            .lines()
            .count()
            - 1) as u64
    };
    assert_eq!(
        (summary["pulses"].as_u64(), summary["events"].as_u64()),
        (
            Some(rows("clamped_triplets.pulses.csv")),
            Some(rows("clamped_triplets.events.csv"))
        )
    );
}

#[test]
fn record_info_rejects_what_is_not_a_recording() {
    let d = Scratch::new("bad");
    let bad = d.path("bad.mcap");
    fs::write(&bad, "hello").unwrap();
    fails(
        &["record", "info", s(&bad)],
        &["recording", "bad.mcap", "not an MCAP file"],
    );
    fails(
        &["record", "info", s(&d.path("none.mcap"))],
        &["cannot read", "none.mcap"],
    );
}

#[test]
fn failed_record_leaves_no_file() {
    let d = Scratch::new("norec");
    let pattern = repo(PATTERN);
    let rec = d.path("missing-dir/t.mcap");
    fails(
        &[
            "simulate",
            "--pattern",
            &pattern,
            "--duration",
            "5",
            "--out",
            s(&d.path("t.csv")),
            "--record",
            s(&rec),
        ],
        &["cannot write", "t.mcap"],
    );
    assert!(d.entries().is_empty(), "{:?}", d.entries());
}

fn png_size(bytes: &[u8]) -> (u32, u32) {
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "not a PNG");
    assert_eq!(&bytes[12..16], b"IHDR");
    let be = |i: usize| u32::from_be_bytes([bytes[i], bytes[i + 1], bytes[i + 2], bytes[i + 3]]);
    (be(16), be(20))
}

fn check_svg(text: &str, needles: &[&str]) {
    assert!(
        text.starts_with("<svg") && text.trim_end().ends_with("</svg>"),
        "not an SVG"
    );
    assert!(text.matches("<polyline").count() + text.matches("<circle").count() >= 3);
    for n in needles {
        assert!(text.contains(n), "{n:?} not in the SVG");
    }
}

#[test]
fn plot_draws_every_input_kind_as_png_and_svg() {
    let d = Scratch::new("plot");
    let (csv, _) = simulate(&d, &["--quiet"]);
    // A trajectory in JSON, with a reference column added.
    let tj = d.path("t.json");
    let pattern = repo(PATTERN);
    ok(&[
        "simulate",
        "--pattern",
        &pattern,
        "--duration",
        "5",
        "--out",
        s(&tj),
        "--format",
        "json",
        "-q",
    ]);
    let mut v = json(&fs::read_to_string(&tj).unwrap());
    let n = v["columns"]["t_s"].as_array().unwrap().len();
    v["columns"]["reference_knee_flexion_deg"] = serde_json::json!(vec![40.0; n]);
    fs::write(&tj, v.to_string()).unwrap();
    let pulses = d.path("p.csv");
    let g = repo("tests/golden/supervise");
    ok(&[
        "pattern",
        "supervise",
        &format!("{g}/clamped_triplets.json"),
        "--limits",
        &format!("{g}/clamped_triplets.limits.toml"),
        "--out",
        s(&pulses),
        "-q",
    ]);
    let sto = repo("crates/myostim-host/testdata/opensim/knee_swing_id.sto");
    let cases: [(&str, &str, usize, &[&str]); 5] = [
        (
            s(&csv),
            "trajectory",
            3,
            &["knee flexion (deg)", "quadriceps"],
        ),
        (s(&tj), "trajectory", 3, &["reference", "muscle force (N)"]),
        (&pattern, "pattern", 2, &["pulse width (µs)", "quadriceps"]),
        (s(&pulses), "pulses", 2, &["phase width (µs)", "channel 1"]),
        (&sto, "opensim", 1, &["knee_angle_moment"]),
    ];
    for (i, (input, kind, panels, needles)) in cases.iter().enumerate() {
        let png = d.path(&format!("{i}.png"));
        let svg = d.path(&format!("{i}.svg"));
        let r = ok(&["plot", input, "--out", s(&png), "--json"]);
        let j = json(&r.stdout);
        assert_eq!(j["kind"], *kind, "{input}");
        assert_eq!(j["panels"].as_array().unwrap().len(), *panels, "{input}");
        let bytes = fs::read(&png).unwrap();
        assert_eq!(
            png_size(&bytes),
            (1000, 60 + 260 * *panels as u32),
            "{input}"
        );
        assert!(bytes.len() > 20_000, "{input}: {} bytes", bytes.len());
        let r = ok(&["plot", input, "--out", s(&svg), "--title", "my title"]);
        assert!(r.stdout.contains(&format!("drew {kind}")), "{}", r.stdout);
        let text = fs::read_to_string(&svg).unwrap();
        check_svg(&text, needles);
        assert!(text.contains("my title"));
    }
}

#[test]
fn plot_errors_name_the_problem_and_leave_nothing() {
    let d = Scratch::new("plotbad");
    let pattern = repo(PATTERN);
    fails(
        &["plot", &pattern, "--out", s(&d.path("x.jpg"))],
        &["x.jpg", ".png or .svg"],
    );
    let junk = d.path("junk.txt");
    fs::write(&junk, "a,b\n1,2\n").unwrap();
    fails(
        &["plot", s(&junk), "--out", s(&d.path("x.png"))],
        &["junk.txt", "cannot tell what to plot"],
    );
    let bad = d.path("bad.csv");
    fs::write(&bad, "t_s,knee_flexion_deg\n0,1\n0.1,oops\n").unwrap();
    fails(
        &["plot", s(&bad), "--out", s(&d.path("x.png"))],
        &[
            "bad.csv",
            "line 3, column 2 ('knee_flexion_deg')",
            "\"oops\"",
        ],
    );
    let nok = d.path("noknee.csv");
    fs::write(&nok, "t_s,x\n0,1\n").unwrap();
    fails(
        &["plot", s(&nok), "--out", s(&d.path("x.svg"))],
        &["without a 'knee_flexion_deg' column"],
    );
    let left: Vec<String> = d
        .entries()
        .into_iter()
        .filter(|e| e.starts_with('x') || e.starts_with('.'))
        .collect();
    assert!(left.is_empty(), "{left:?}");
}

#[test]
fn simulate_writes_an_opensim_motion() {
    let d = Scratch::new("mot");
    let mot = d.path("t.mot");
    let pattern = repo(PATTERN);
    ok(&[
        "simulate",
        "--pattern",
        &pattern,
        "--duration",
        "5",
        "--out",
        s(&mot),
        "--format",
        "mot",
        "-q",
    ]);
    let text = fs::read_to_string(&mot).unwrap();
    assert!(text.starts_with("myostim knee simulation\nversion=1\nnRows=5001\nnColumns=16\ninDegrees=yes\nendheader\ntime\tknee_angle_r\tknee_flexion_deg\t"), "{}", &text[..200]);
    let t = myostim_host::opensim::StoTable::load(&mot).unwrap();
    assert_eq!(t.to_text(), text, "read back identically");
    let flex = t.column("knee_flexion_deg").unwrap();
    let angle = t.column("knee_angle_r").unwrap();
    assert!(flex.iter().zip(angle).all(|(f, a)| *a == -*f));
}

#[test]
fn validate_json_summary() {
    let pattern = repo(PATTERN);
    let v = json(&ok(&["pattern", "validate", &pattern, "--json"]).stdout);
    assert_eq!(v["valid"], true);
    assert_eq!(v["channels"], serde_json::json!(["quadriceps"]));
    assert_eq!(v["duration_s"], 5.0);
}
