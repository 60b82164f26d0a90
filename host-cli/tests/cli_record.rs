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

fn read_csv(p: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = fs::read_to_string(p).unwrap();
    let mut lines = text.lines();
    let head: Vec<String> = lines
        .next()
        .unwrap()
        .split(',')
        .map(str::to_string)
        .collect();
    let rows = lines
        .map(|l| {
            l.split(',')
                .map(|x| x.parse().unwrap_or(f64::NAN))
                .collect()
        })
        .collect();
    (head, rows)
}

/// Equal within 1e-12 relative (what a JSON or CSV round trip of an f64 keeps), NaN = NaN.
fn same(a: f64, b: f64) -> bool {
    (a.is_nan() && b.is_nan()) || (a - b).abs() <= 1e-12 * a.abs().max(b.abs()).max(1.0)
}

#[test]
fn synthesize_records_iterations_trajectory_and_pulses() {
    use myostim_host::record::Recording;
    let d = Scratch::new("synth");
    let (out, report, rec) = (d.path("p.json"), d.path("r.json"), d.path("s.mcap"));
    ok(&[
        "synthesize",
        "--quiet",
        "--strategy",
        "tracking",
        "--samples",
        "10",
        "--out",
        s(&out),
        "--report",
        s(&report),
        "--record",
        s(&rec),
    ]);
    let r = json(&fs::read_to_string(&report).unwrap());
    let hist = r["history"].as_array().unwrap();
    let recording = Recording::read(&rec).unwrap();
    assert_eq!(recording.metadata["command"], "synthesize");
    assert_eq!(recording.metadata["status"], "converged");
    let topics: Vec<&str> = recording
        .channels
        .iter()
        .map(|c| c.topic.as_str())
        .collect();
    assert_eq!(
        topics,
        [
            "/synthesis/iterations",
            "/knee/state",
            "/muscle/quadriceps/state",
            "/muscle/hamstrings/state",
            "/stim/pulses"
        ]
    );
    let it = recording.channel("/synthesis/iterations").unwrap();
    assert_eq!(it.schema_name, "myostim.SynthesisIteration");
    assert_eq!(it.log_time_ns.len(), hist.len());
    assert!(
        it.log_time_ns.windows(2).all(|w| w[0] <= w[1]),
        "wall times in order"
    );
    for (key, field) in [
        ("iteration", "iteration"),
        ("cost", "cost"),
        ("violation", "violation_tolerances"),
        ("step", "step"),
        ("radius", "trust_radius"),
        ("penalty", "penalty"),
    ] {
        let col = it.numbers(field).unwrap();
        for (h, &x) in hist.iter().zip(col) {
            assert!(
                same(h[key].as_f64().unwrap(), x),
                "{field}: {} vs {x}",
                h[key]
            );
        }
    }
    let acc = it.numbers("accepted").unwrap();
    for (h, &x) in hist.iter().zip(acc) {
        assert_eq!(h["accepted"].as_bool().unwrap(), x == 1.0);
    }
    // The 5 s trajectory at 1 ms, and the pulses the supervisor delivered.
    let knee = recording.channel("/knee/state").unwrap();
    assert_eq!(knee.log_time_ns.len(), 5001);
    let final_deg = *knee.numbers("knee_flexion_deg").unwrap().last().unwrap();
    assert!(
        (final_deg - r["criteria"]["final_angle_deg"].as_f64().unwrap()).abs() < 1e-9,
        "{final_deg}"
    );
    let pulses = recording.channel("/stim/pulses").unwrap();
    assert_eq!(
        pulses.log_time_ns.len() as u64,
        r["supervisor"]["pulses"].as_u64().unwrap()
    );
}

#[test]
fn coactuate_records_frames_and_muscle_states() {
    use myostim_host::record::{Column, Recording};
    let d = Scratch::new("coact");
    let (out, rec) = (d.path("out"), d.path("c.mcap"));
    let data = repo("data/gait2392_walk");
    ok(&[
        "coactuate",
        "--quiet",
        "--data",
        &data,
        "--out",
        s(&out),
        "--record",
        s(&rec),
    ]);
    let (head, rows) = read_csv(&out.join("activations.csv"));
    let (ohead, orows) = read_csv(&out.join("orthosis.csv"));
    let recording = Recording::read(&rec).unwrap();
    let muscles = &head[3..];
    assert_eq!(recording.channels.len(), 1 + muscles.len());
    let frame = recording.channel("/coactuation/frame").unwrap();
    assert_eq!(frame.schema_name, "myostim.CoactuationFrame");
    assert_eq!(frame.log_time_ns.len(), rows.len());
    assert_eq!(frame.log_time_ns[0], 0);
    let status = frame.numbers("status_code").unwrap();
    for (k, row) in rows.iter().enumerate() {
        assert!(same(frame.numbers("t_s").unwrap()[k], row[0]));
        assert_eq!(status[k], row[2], "frame {k}");
        for (m, name) in muscles.iter().enumerate() {
            let x = frame.numbers(&format!("{name}_activation")).unwrap()[k];
            assert!(
                same(x, row[3 + m]),
                "{name} frame {k}: {x} vs {}",
                row[3 + m]
            );
        }
    }
    // Orthosis and muscle torques per joint, as orthosis.csv has them.
    for (c, h) in ohead.iter().enumerate().skip(3) {
        let field = h
            .replace("_muscle_Nm", "_muscles_N_m")
            .replace("_Nm", "_N_m");
        if h == "max_effort" {
            continue;
        }
        let col = frame.numbers(&field).unwrap_or_else(|| panic!("{field}"));
        for (k, row) in orows.iter().enumerate() {
            assert!(same(col[k], row[c]), "{field} frame {k}");
        }
    }
    for name in muscles {
        let m = recording.channel(&format!("/muscle/{name}/state")).unwrap();
        assert_eq!(m.log_time_ns, frame.log_time_ns);
        let fields: Vec<&str> = m.fields.iter().map(|(f, _)| f.as_str()).collect();
        assert_eq!(
            fields,
            ["t_s", "activation", "force_N", "stimulus_mA", "excitation"]
        );
        assert!(m
            .fields
            .iter()
            .all(|(_, c)| matches!(c, Column::Numbers(_))));
    }
}

#[test]
fn coactuate_reads_opensim_files_and_writes_sto_beside_the_csvs() {
    use myostim_host::coactuation::Dataset;
    use myostim_host::opensim::StoTable;
    let d = Scratch::new("coact-sto");
    let data = repo("data/gait2392_walk");
    let sto = d.path("sto");
    fs::create_dir_all(&sto).unwrap();
    Dataset::load_csv_dir(Path::new(&data), None, None)
        .unwrap()
        .save_sto_dir(&sto)
        .unwrap();
    let (a, b) = (d.path("from_csv"), d.path("from_sto"));
    ok(&["coactuate", "--quiet", "--data", &data, "--out", s(&a)]);
    ok(&[
        "coactuate",
        "--quiet",
        "--data",
        &data,
        "--sto",
        s(&sto),
        "--out",
        s(&b),
    ]);
    // The same solution, to the last digit (pct is recomputed from the times: skip it).
    for name in ["activations.csv", "orthosis.csv", "fes.csv"] {
        let (ha, ra) = read_csv(&a.join(name));
        let (hb, rb) = read_csv(&b.join(name));
        assert_eq!(ha, hb);
        for (x, y) in ra.iter().zip(&rb) {
            for (c, (p, q)) in x.iter().zip(y).enumerate() {
                assert!(
                    ha[c] == "pct" || same(*p, *q),
                    "{name} {}: {p} vs {q}",
                    ha[c]
                );
            }
        }
    }
    // activations.sto holds what activations.csv holds, in OpenSim's layout.
    let (head, rows) = read_csv(&a.join("activations.csv"));
    let t = StoTable::load(&a.join("activations.sto")).unwrap();
    assert!(!t.in_degrees);
    assert_eq!(&t.labels[1..], &head[3..]);
    assert_eq!(t.n_rows(), rows.len());
    for (k, row) in rows.iter().enumerate() {
        for (m, name) in head[3..].iter().enumerate() {
            assert!(same(t.column(name).unwrap()[k], row[3 + m]), "{name} {k}");
        }
    }
    let text = fs::read_to_string(a.join("fes.sto")).unwrap();
    assert!(
        text.starts_with("fes\nversion=1\nnRows=101\n"),
        "{text:.80}"
    );
    assert!(text.contains("stimulus_unit=mA\n") && text.contains("endheader\ntime\t"));
    // A missing OpenSim file is named.
    fs::remove_file(sto.join("coordinates.sto")).unwrap();
    fails(
        &[
            "coactuate",
            "--data",
            &data,
            "--sto",
            s(&sto),
            "--out",
            s(&b),
        ],
        &["coordinates.sto"],
    );
}
