//! Integration tests of the binary's recordings: `--record` on `simulate`, `pattern
//! supervise`, `synthesize` and `coactuate`, `record info`, `record convert-firmware`,
//! `simulate --format mot`; exit codes, messages, and that a failed run leaves no file.
//! (Pictures: `cli_plot.rs`.)

use std::fs;
use std::path::Path;

mod common;

use common::{
    fails, json, repo, run_ok as ok, s, simulate_args, simulate_recorded as simulate, simulate_to,
    supervise_clamped_triplets, Scratch, PATTERN, SUPERVISE_GOLDEN,
};

#[test]
fn simulate_records_knee_and_muscle_channels() {
    let d = Scratch::new("rec", "sim");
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
    let d = Scratch::new("rec", "sup");
    let rec = d.out("s.mcap");
    let g = repo(SUPERVISE_GOLDEN);
    let r = supervise_clamped_triplets(&d.out("p.csv"), &["--record", s(&rec), "--json"]);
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
    let d = Scratch::new("rec", "bad");
    let bad = d.out("bad.mcap");
    fs::write(&bad, "hello").unwrap();
    fails(
        &["record", "info", s(&bad)],
        &["recording", "bad.mcap", "not an MCAP file"],
    );
    fails(
        &["record", "info", s(&d.out("none.mcap"))],
        &["cannot read", "none.mcap"],
    );
}

#[test]
fn failed_record_leaves_no_file() {
    let d = Scratch::new("rec", "norec");
    let pattern = repo(PATTERN);
    let rec = d.out("missing-dir/t.mcap");
    let out = d.out("t.csv");
    fails(
        &simulate_args(&pattern, &out, &["--record", s(&rec)]),
        &["cannot write", "t.mcap"],
    );
    assert!(d.out_entries().is_empty(), "{:?}", d.out_entries());
}

#[test]
fn simulate_writes_an_opensim_motion() {
    let d = Scratch::new("rec", "mot");
    let mot = d.out("t.mot");
    simulate_to(&mot, &["--format", "mot", "-q"]);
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
    let d = Scratch::new("rec", "synth");
    let (out, report, rec) = (d.out("p.json"), d.out("r.json"), d.out("s.mcap"));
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
    let d = Scratch::new("rec", "coact");
    let (out, rec) = (d.out("out"), d.out("c.mcap"));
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
    let d = Scratch::new("rec", "coact-sto");
    let data = repo("data/gait2392_walk");
    let sto = d.out("sto");
    fs::create_dir_all(&sto).unwrap();
    Dataset::load_csv_dir(Path::new(&data), None, None)
        .unwrap()
        .save_sto_dir(&sto)
        .unwrap();
    let (a, b) = (d.out("from_csv"), d.out("from_sto"));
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

/// The golden patterns of tests/golden/supervise.
const GOLDEN: [&str; 4] = [
    "clamped_triplets",
    "quadriceps_ramp_20hz",
    "two_channels_doublets_ramps",
    "variable_frequency_pauses",
];

/// Encodes a golden pattern as the firmware receives it (with its limits file if any),
/// and records the host's supervision of those bytes.
fn host_recording(d: &Scratch, name: &str) -> (String, std::path::PathBuf) {
    let g = repo(SUPERVISE_GOLDEN);
    let bin = d.out(&format!("{name}.bin"));
    let limits = format!("{g}/{name}.limits.toml");
    let json_path = format!("{g}/{name}.json");
    let mut enc = vec!["pattern", "encode", &json_path, "--out", s(&bin)];
    if Path::new(&limits).exists() {
        enc.extend(["--limits", &limits]);
    }
    ok(&enc);
    let rec = d.out(&format!("{name}.host.mcap"));
    ok(&[
        "pattern",
        "supervise",
        s(&bin),
        "--out",
        s(&d.out(&format!("{name}.host.csv"))),
        "--events",
        s(&d.out(&format!("{name}.host.events.csv"))),
        "--record",
        s(&rec),
        "-q",
    ]);
    (s(&bin).to_string(), rec)
}

/// The pulses and events channels of a recording, compared as text (NaN = NaN).
fn stim_channels(p: &Path) -> String {
    let rec = myostim_host::record::Recording::read(p).unwrap();
    let topics: Vec<&str> = rec.channels.iter().map(|c| c.topic.as_str()).collect();
    assert_eq!(
        topics,
        ["/stim/pulses", "/safety/events"],
        "{}",
        p.display()
    );
    format!("{:?}", rec.channels)
}

#[test]
fn a_firmware_log_gives_the_host_recordings_messages() {
    let d = Scratch::new("rec", "fw");
    let data = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/firmware");
    // The host's recording of every golden pattern, made once for both checks.
    let hosts = GOLDEN.map(|name| host_recording(&d, name));
    let host_of = |name: &str| {
        let i = GOLDEN.iter().position(|g| *g == name).unwrap();
        hosts[i].clone()
    };
    // Logs of the firmware itself (QEMU) on two golden patterns.
    for (name, pulses, events) in [
        ("clamped_triplets", 59, 92),
        ("two_channels_doublets_ramps", 118, 7),
    ] {
        let (bin, host) = host_of(name);
        let out = d.out(&format!("{name}.fw.mcap"));
        let log = format!("{data}/{name}.log");
        let r = ok(&[
            "record",
            "convert-firmware",
            &log,
            "--pattern",
            &bin,
            "--out",
            s(&out),
            "--json",
        ]);
        let v = json(&r.stdout);
        assert_eq!(
            (v["pulses"].as_u64(), v["events"].as_u64()),
            (Some(pulses), Some(events))
        );
        assert_eq!(v["exit_status"], 0);
        assert_eq!(stim_channels(&out), stim_channels(&host), "{name}");
        let info = json(&ok(&["record", "info", s(&out), "--json"]).stdout);
        assert_eq!(info["metadata"]["command"], "record convert-firmware");
        assert_eq!(info["metadata"]["firmware_exit_status"], "0");
        assert_eq!(info["metadata"]["tick_us"], "1000");
    }
    // Every golden pattern: a log written from the host's own pulse and event lists in
    // the firmware's format (event values as the bits of their f64, `x` + 16 hex
    // digits), converted, gives the host recording's messages.
    for (name, (bin, host)) in GOLDEN.into_iter().zip(&hosts) {
        let pulses = fs::read_to_string(d.out(&format!("{name}.host.csv"))).unwrap();
        let events = fs::read_to_string(d.out(&format!("{name}.host.events.csv"))).unwrap();
        let channels = json(&ok(&["pattern", "validate", bin, "--json"]).stdout)["channels"]
            .as_array()
            .unwrap()
            .len();
        let mut log = format!("i,channels {channels},end_us 0,tick_us 1000\n");
        let mut n = 0;
        for row in pulses.lines().skip(1) {
            let f: Vec<&str> = row.split(',').collect();
            let ua = (f[4].parse::<f64>().unwrap() * 1000.0).round() as u64;
            log += &format!("p,{},{},{},{ua},{},{},{ua}\n", f[0], f[1], f[2], f[3], f[2]);
            n += 1;
        }
        for row in events.lines().skip(1) {
            let f: Vec<&str> = row.split(',').collect();
            let x = |v: &str| format!("x{:016x}", v.parse::<f64>().unwrap().to_bits());
            log += &format!(
                "e,{},{},{},{},{},{},{}\n",
                f[0],
                f[1],
                f[2],
                x(f[3]),
                x(f[4]),
                x(f[5]),
                f[6]
            );
        }
        log += &format!("s,emitted {n},outputs enabled\nq,0\n");
        let path = d.write_input(&format!("{name}.log"), &log);
        let out = d.out(&format!("{name}.made.mcap"));
        ok(&[
            "record",
            "convert-firmware",
            s(&path),
            "--pattern",
            bin,
            "--out",
            s(&out),
            "-q",
        ]);
        assert_eq!(stim_channels(&out), stim_channels(host), "{name}");
    }
}

#[test]
fn a_bad_firmware_log_names_line_and_problem_and_writes_nothing() {
    let d = Scratch::new("rec", "fwbad");
    let data = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/firmware");
    let good = fs::read_to_string(format!("{data}/two_channels_doublets_ramps.log")).unwrap();
    let lines: Vec<&str> = good.lines().collect();
    let third_pulse = lines
        .iter()
        .enumerate()
        .filter(|(_, l)| l.starts_with("p,"))
        .nth(2)
        .unwrap()
        .0;
    let with = |k: usize, line: &str| {
        let mut v = lines.clone();
        v[k] = line;
        v.join("\n") + "\n"
    };
    let out = d.out("x.mcap");
    for (text, needles) in [
        (
            with(third_pulse, "p,60000,0,200,20000,100,190,20000"),
            vec![format!("line {}: unbalanced pulse", third_pulse + 1)],
        ),
        (
            with(third_pulse, "p,60000,0,20o,20000,100,200,20000"),
            vec![format!(
                "line {}: first phase width (µs) \"20o\"",
                third_pulse + 1
            )],
        ),
        (
            with(third_pulse, "p,60000,0,200"),
            vec![format!(
                "line {}: 'p' line with 4 fields, expected 8",
                third_pulse + 1
            )],
        ),
        (
            with(0, "i,channels two,end_us 2000000,tick_us 1000"),
            vec!["line 1: malformed 'i' line".to_string()],
        ),
        (
            // A lost pulse line: the end's count tells.
            lines
                .iter()
                .enumerate()
                .filter(|&(k, _)| k != third_pulse)
                .map(|(_, l)| *l)
                .collect::<Vec<_>>()
                .join("\n"),
            vec!["says 118 pulses were emitted, the log has 117".to_string()],
        ),
        (
            "x,pattern refused: bad CRC\nq,2\n".to_string(),
            vec!["the firmware played nothing: pattern refused: bad CRC".to_string()],
        ),
    ] {
        let log = d.write_input("bad.log", &text);
        let mut n: Vec<&str> = needles.iter().map(String::as_str).collect();
        n.push("bad.log");
        fails(
            &["record", "convert-firmware", s(&log), "--out", s(&out)],
            &n,
        );
        assert!(d.out_entries().is_empty(), "{:?}", d.out_entries());
    }
    // A pattern whose channels do not match the log's.
    let one = repo(PATTERN);
    let log = d.write_input("good.log", &good);
    fails(
        &[
            "record",
            "convert-firmware",
            s(&log),
            "--pattern",
            &one,
            "--out",
            s(&out),
        ],
        &[
            "the pattern has 1 channels, the log's 'i' line says 2",
            "good.log",
        ],
    );
    assert!(d.out_entries().is_empty(), "{:?}", d.out_entries());
}
