//! Integration tests of `myostim pattern validate | supervise | encode | decode` and
//! `myostim limits show`: they run the built binary and check its exit codes, standard
//! output and error, and the files it writes (byte for byte against the golden corpus
//! in `tests/golden/supervise/`) or must not write.

use std::fs;
use std::path::{Path, PathBuf};

/// The binary under test.
mod common;

use common::{run, run_ok, s, Run, Scratch};

/// The golden corpus of supervised patterns.
fn golden_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/golden/supervise")
}

/// Every golden pattern (`NAME.json`), sorted.
fn cases() -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = fs::read_dir(golden_dir())
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "json"))
        .collect();
    v.sort();
    assert!(v.len() >= 4, "the golden corpus has {} patterns", v.len());
    v
}

/// A golden case's own limits file, if it has one.
fn case_limits(case: &Path) -> Option<PathBuf> {
    let p = case.with_extension("limits.toml");
    p.exists().then_some(p)
}

fn golden(case: &Path, ext: &str) -> String {
    let p = case.with_extension(ext);
    fs::read_to_string(&p).unwrap_or_else(|_| panic!("missing {}", p.display()))
}

/// Runs a command that must fail with exit code 1: stderr starts with `Error: `,
/// contains every needle, no panic, and the output directory is still empty.
fn assert_fails(scratch: &Scratch, args: &[&str], needles: &[&str]) -> Run {
    let r = run(args);
    assert_eq!(r.code, Some(1), "myostim {args:?}: wrong exit code: {r:#?}");
    assert!(
        !r.stderr.contains("panicked"),
        "myostim {args:?} panicked: {}",
        r.stderr
    );
    assert!(
        r.stderr.starts_with("Error: "),
        "myostim {args:?}: stderr does not start with 'Error: ': {}",
        r.stderr
    );
    for n in needles {
        assert!(
            r.stderr.contains(n),
            "myostim {args:?}: stderr does not name {n:?}: {}",
            r.stderr
        );
    }
    assert!(
        scratch.out_entries().is_empty(),
        "myostim {args:?} failed but left files behind: {:?}",
        scratch.out_entries()
    );
    r
}

/// Supervises `pattern` (with `limits` if given) into `out/pulses.csv` and
/// `out/events.csv`; returns their text and removes them.
fn supervise_texts(scratch: &Scratch, pattern: &Path, limits: Option<&Path>) -> (String, String) {
    let (p, e) = (scratch.out("pulses.csv"), scratch.out("events.csv"));
    let mut args = vec!["pattern", "supervise", s(pattern)];
    if let Some(l) = limits {
        args.extend(["--limits", s(l)]);
    }
    args.extend(["--out", s(&p), "--events", s(&e)]);
    let r = run_ok(&args);
    assert!(r.stdout.contains("pulses emitted"), "{}", r.stdout);
    let texts = (
        fs::read_to_string(&p).unwrap(),
        fs::read_to_string(&e).unwrap(),
    );
    scratch.clear_out();
    texts
}

/// A two-channel pattern with three violations of the default (surface) limits:
/// channel 0 ('quadriceps') sample 0 at 110 mA, channel 1 ('hamstrings') sample 1 at
/// 120 mA and sample 2 at 150 Hz (the limits: 100 mA, 100 Hz).
const OVER_LIMITS: &str = r#"{
  "format": "myostim-pattern", "version": 1, "duration_s": 2.0,
  "channels": [
    {"muscle": "quadriceps", "t_s": [0, 1], "pulse_width_us": 200,
     "amplitude_mA": [110, 40], "frequency_Hz": 20},
    {"muscle": "hamstrings", "t_s": [0, 0.5, 1], "pulse_width_us": [200, 300, 100],
     "amplitude_mA": [40, 120, 30], "frequency_Hz": [20, 20, 150]}
  ]
}"#;

const OVER_LIMITS_LINES: [&str; 3] = [
    "channel 0 ('quadriceps'), sample 0: amplitude 110 mA breaks the limit of 100 mA",
    "channel 1 ('hamstrings'), sample 1: amplitude 120 mA breaks the limit of 100 mA",
    "channel 1 ('hamstrings'), sample 2: frequency 150 Hz breaks the limit of 100 Hz",
];

// ---------------------------------------------------------------------------------
// pattern validate
// ---------------------------------------------------------------------------------

#[test]
fn validate_accepts_every_golden_pattern_within_its_limits() {
    for case in cases() {
        let mut args = vec!["pattern", "validate", s(&case)];
        let limits = case_limits(&case);
        if let Some(l) = &limits {
            args.extend(["--limits", s(l)]);
        }
        let r = run_ok(&args);
        assert!(
            r.stdout.contains("valid") && r.stdout.contains("within the limits"),
            "{}",
            r.stdout
        );
    }
}

#[test]
fn validate_lists_every_violation_with_channel_sample_value_and_limit() {
    let sc = Scratch::new("cli-pattern", "validate_violations");
    let pat = sc.write_input("over.json", OVER_LIMITS);
    let r = assert_fails(
        &sc,
        &["pattern", "validate", s(&pat)],
        &[s(&pat), "3 violation(s) of the limits"],
    );
    for line in OVER_LIMITS_LINES {
        assert!(
            r.stderr.lines().any(|l| l == line),
            "missing violation line {line:?} in:\n{}",
            r.stderr
        );
    }
    // Exactly those: the header line and one line per violation.
    assert_eq!(r.stderr.trim_end().lines().count(), 4, "{}", r.stderr);
}

#[test]
fn validate_applies_the_limits_file() {
    let sc = Scratch::new("cli-pattern", "validate_limits");
    let pat = sc.write_input("over.json", OVER_LIMITS);
    // Wider limits (still under the code's 130 mA and 200 Hz ceilings) admit it …
    let wide = sc.write_input(
        "wide.toml",
        "[channels.default]\nmax_amplitude_mA = 125\nmax_frequency_Hz = 150\n",
    );
    run_ok(&["pattern", "validate", s(&pat), "--limits", s(&wide)]);
    // … narrower ones on one channel refuse a golden pattern that the defaults admit.
    let case = golden_dir().join("quadriceps_ramp_20hz.json");
    run_ok(&["pattern", "validate", s(&case)]);
    let narrow = sc.write_input("narrow.toml", "[channels.0]\nmax_amplitude_mA = 35\n");
    assert_fails(
        &sc,
        &["pattern", "validate", s(&case), "--limits", s(&narrow)],
        &["channel 0 ('quadriceps'), sample 0: amplitude 40 mA breaks the limit of 35 mA"],
    );
    let implanted = sc.write_input(
        "implanted.toml",
        "[channels.default]\nkind = \"implanted\"\n",
    );
    assert_fails(
        &sc,
        &["pattern", "validate", s(&case), "--limits", s(&implanted)],
        &["amplitude 40 mA breaks the limit of 20 mA"],
    );
}

// ---------------------------------------------------------------------------------
// pattern supervise
// ---------------------------------------------------------------------------------

#[test]
fn supervise_writes_the_golden_pulses_and_events_byte_for_byte() {
    let sc = Scratch::new("cli-pattern", "supervise_golden");
    for case in cases() {
        let (pulses, events) = supervise_texts(&sc, &case, case_limits(&case).as_deref());
        assert!(
            pulses == golden(&case, "pulses.csv"),
            "{}: pulses differ from the golden file",
            case.display()
        );
        assert!(
            events == golden(&case, "events.csv"),
            "{}: events differ from the golden file",
            case.display()
        );
    }
}

#[test]
fn supervise_applies_the_limits_file() {
    let sc = Scratch::new("cli-pattern", "supervise_limits");
    let case = golden_dir().join("clamped_triplets.json");
    let own = case_limits(&case).expect("clamped_triplets has its own limits");
    let (with, with_events) = supervise_texts(&sc, &case, Some(&own));
    let (without, without_events) = supervise_texts(&sc, &case, None);
    assert_ne!(with, without, "the limits file changed nothing");
    // The case's limits cap duty and train length; the defaults do not trip them.
    assert!(with_events.contains("duty_exceeded") && with_events.contains("train_too_long"));
    assert!(
        !without_events.contains("duty_exceeded") && !without_events.contains("train_too_long")
    );
    assert!(with.lines().count() < without.lines().count());
    // A smaller amplitude step makes a longer ramp: 40 mA in 5 mA steps.
    let ramp = golden_dir().join("quadriceps_ramp_20hz.json");
    let step = sc.write_input(
        "step.toml",
        "[channels.default]\nmax_amplitude_step_mA = 5\n",
    );
    let (pulses, events) = supervise_texts(&sc, &ramp, Some(&step));
    let amps: Vec<&str> = pulses
        .lines()
        .skip(1)
        .take(9)
        .map(|l| l.split(',').nth(4).unwrap())
        .collect();
    assert_eq!(
        amps,
        ["5.000", "10.000", "15.000", "20.000", "25.000", "30.000", "35.000", "40.000", "40.000"]
    );
    assert_eq!(
        events.matches("amplitude_rate_limited").count(),
        7,
        "{events}"
    );
}

#[test]
fn supervise_json_summary_counts_what_it_wrote() {
    let sc = Scratch::new("cli-pattern", "supervise_json");
    let case = golden_dir().join("clamped_triplets.json");
    let limits = case_limits(&case).unwrap();
    let out = sc.out("p.csv");
    let r = run_ok(&[
        "pattern",
        "supervise",
        s(&case),
        "--limits",
        s(&limits),
        "--out",
        s(&out),
        "--json",
    ]);
    let v: serde_json::Value = serde_json::from_str(r.stdout.trim()).expect("JSON summary");
    let pulses = golden(&case, "pulses.csv").lines().count() - 1;
    let events_text = golden(&case, "events.csv");
    assert_eq!(v["pulses"], pulses);
    assert_eq!(v["events"], events_text.lines().count() - 1);
    let counts = v["counts"].as_array().unwrap();
    for c in counts {
        // A device-wide event has a null channel in JSON, an empty one in the CSV.
        let ch = c["channel"]
            .as_u64()
            .map(|c| c.to_string())
            .unwrap_or_default();
        let ev = c["event"].as_str().unwrap();
        let n = events_text
            .lines()
            .skip(1)
            .filter(|l| {
                let f: Vec<&str> = l.split(',').collect();
                f[1] == ch && f[2] == ev
            })
            .count();
        assert_eq!(c["count"], n, "{c}");
    }
    assert_eq!(
        counts
            .iter()
            .map(|c| c["count"].as_u64().unwrap())
            .sum::<u64>(),
        events_text.lines().count() as u64 - 1
    );
    assert_eq!(
        fs::read_to_string(&out).unwrap(),
        golden(&case, "pulses.csv")
    );
}

#[test]
fn supervise_refuses_a_pattern_over_the_limits_and_writes_nothing() {
    let sc = Scratch::new("cli-pattern", "supervise_refuses");
    let pat = sc.write_input("over.json", OVER_LIMITS);
    let (p, e) = (sc.out("p.csv"), sc.out("e.csv"));
    let r = assert_fails(
        &sc,
        &[
            "pattern",
            "supervise",
            s(&pat),
            "--out",
            s(&p),
            "--events",
            s(&e),
        ],
        &["3 violation(s)"],
    );
    for line in OVER_LIMITS_LINES {
        assert!(r.stderr.contains(line), "{line:?} in {}", r.stderr);
    }
}

// ---------------------------------------------------------------------------------
// pattern encode / decode
// ---------------------------------------------------------------------------------

#[test]
fn encode_decode_round_trip() {
    let sc = Scratch::new("cli-pattern", "round_trip");
    for case in cases() {
        let bin = sc.input("p.bin");
        let r = run_ok(&["pattern", "encode", s(&case), "--out", s(&bin)]);
        let bytes = fs::read(&bin).unwrap();
        assert!(
            r.stdout.contains(&format!("({} bytes)", bytes.len())),
            "{}",
            r.stdout
        );
        assert_eq!(bytes[0], 2, "the version byte");
        // decode to a file and to stdout give the same JSON
        let json = sc.out("p.json");
        run_ok(&["pattern", "decode", s(&bin), "--out", s(&json)]);
        let text = fs::read_to_string(&json).unwrap();
        assert_eq!(run_ok(&["pattern", "decode", s(&bin)]).stdout, text);
        assert!(text.contains("\"channel0\""), "{text}");
        // the decoded JSON encodes to the same bytes
        let again = sc.input("again.bin");
        run_ok(&["pattern", "encode", s(&json), "--out", s(&again)]);
        assert_eq!(fs::read(&again).unwrap(), bytes, "{}", case.display());
        sc.clear_out();
        // the device form supervises to the golden files too
        let (pulses, events) = supervise_texts(&sc, &bin, case_limits(&case).as_deref());
        assert!(pulses == golden(&case, "pulses.csv"), "{}", case.display());
        assert!(events == golden(&case, "events.csv"), "{}", case.display());
        run_ok(&["pattern", "validate", s(&bin)]);
    }
}

#[test]
fn embedded_limits_tighten_the_players() {
    let sc = Scratch::new("cli-pattern", "embedded");
    let case = golden_dir().join("quadriceps_ramp_20hz.json");
    let step = sc.write_input(
        "step.toml",
        "[channels.default]\nmax_amplitude_step_mA = 5\n",
    );
    let bin = sc.input("p.bin");
    run_ok(&[
        "pattern",
        "encode",
        s(&case),
        "--limits",
        s(&step),
        "--out",
        s(&bin),
    ]);
    // The .bin carries the stricter step: played without --limits it ramps as with them.
    assert_eq!(
        supervise_texts(&sc, &bin, None),
        supervise_texts(&sc, &case, Some(&step))
    );
    assert_ne!(
        supervise_texts(&sc, &bin, None),
        supervise_texts(&sc, &case, None)
    );
    // Limits the pattern breaks cannot be embedded.
    let narrow = sc.write_input("narrow.toml", "[channels.0]\nmax_amplitude_mA = 35\n");
    let out = sc.out("p.bin");
    assert_fails(
        &sc,
        &[
            "pattern",
            "encode",
            s(&case),
            "--limits",
            s(&narrow),
            "--out",
            s(&out),
        ],
        &["amplitude 40 mA breaks the limit of 35 mA"],
    );
}

/// Every single-bit flip and every truncation of `bytes`, and one byte appended.
fn corruptions(bytes: &[u8]) -> Vec<(String, Vec<u8>)> {
    let mut v = Vec::new();
    for i in 0..bytes.len() {
        for bit in 0..8 {
            let mut b = bytes.to_vec();
            b[i] ^= 1 << bit;
            v.push((format!("bit {bit} of byte {i} flipped"), b));
        }
    }
    for n in 0..bytes.len() {
        v.push((format!("truncated to {n} bytes"), bytes[..n].to_vec()));
    }
    let mut longer = bytes.to_vec();
    longer.push(0);
    v.push(("one byte appended".into(), longer));
    v
}

#[test]
fn corrupted_device_bytes_are_rejected_and_nothing_is_written() {
    let sc = Scratch::new("cli-pattern", "corrupted");
    let case = golden_dir().join("quadriceps_ramp_20hz.json");
    let bin = sc.input("good.bin");
    run_ok(&["pattern", "encode", s(&case), "--out", s(&bin)]);
    let good = fs::read(&bin).unwrap();
    let bad_path = sc.input("bad.bin");
    let json = sc.out("p.json");
    let all = corruptions(&good);
    assert_eq!(all.len(), 9 * good.len() + 1);
    for (i, (what, bad)) in all.iter().enumerate() {
        fs::write(&bad_path, bad).unwrap();
        let r = run(&["pattern", "decode", s(&bad_path), "--out", s(&json)]);
        assert_eq!(r.code, Some(1), "{what}: accepted: {r:#?}");
        assert!(
            r.stderr
                .starts_with(&format!("Error: device pattern {}: ", s(&bad_path))),
            "{what}: {}",
            r.stderr
        );
        assert!(
            sc.out_entries().is_empty(),
            "{what}: left {:?}",
            sc.out_entries()
        );
        // Supervising and validating the same bytes fail the same way (every 7th case,
        // to keep the test short).
        if i % 7 == 0 {
            let (p, e) = (sc.out("p.csv"), sc.out("e.csv"));
            let args = [
                "pattern",
                "supervise",
                s(&bad_path),
                "--out",
                s(&p),
                "--events",
                s(&e),
            ];
            assert_fails(&sc, &args, &["device pattern"]);
            assert_fails(
                &sc,
                &["pattern", "validate", s(&bad_path)],
                &["device pattern"],
            );
        }
    }
    // The reasons are named.
    fs::write(&bad_path, &good[..good.len() - 1]).unwrap();
    assert_fails(&sc, &["pattern", "decode", s(&bad_path)], &["bad CRC"]);
    fs::write(&bad_path, b"").unwrap();
    assert_fails(
        &sc,
        &["pattern", "decode", s(&bad_path)],
        &["0 bytes: too short"],
    );
    // A JSON pattern is not device bytes.
    assert_fails(&sc, &["pattern", "decode", s(&case)], &["device pattern"]);
}

// ---------------------------------------------------------------------------------
// Limits files
// ---------------------------------------------------------------------------------

#[test]
fn bad_limits_files_name_the_key_and_the_value() {
    let sc = Scratch::new("cli-pattern", "bad_limits");
    let case = golden_dir().join("quadriceps_ramp_20hz.json");
    let bad: [(&str, &[&str]); 5] = [
        (
            "[device]\nwatchdog = 3\n",
            &[
                "line 2: device.watchdog: unknown key",
                "watchdog_timeout_ms",
            ],
        ),
        (
            "[channels.default]\nmax_current_mA = 50\n",
            &[
                "channels.default.max_current_mA: unknown key",
                "max_amplitude_mA",
            ],
        ),
        (
            "[channels.3]\nmax_phase_width_us = 421\n",
            &["channels.3.max_phase_width_us = 421", "[0, 420]"],
        ),
        (
            "[channels.default]\nmax_amplitude_mA = 131\n",
            &["channels.default.max_amplitude_mA = 131", "130]"],
        ),
        (
            "[channels.1]\nmax_frequency_Hz = -5\n",
            &["channels.1.max_frequency_Hz = -5"],
        ),
    ];
    for (i, (text, needles)) in bad.iter().enumerate() {
        let lim = sc.write_input(&format!("bad{i}.toml"), text);
        let mut with_path = needles.to_vec();
        with_path.push(s(&lim));
        let (p, e) = (sc.out("p.csv"), sc.out("e.csv"));
        let bin = sc.out("p.bin");
        let commands: [Vec<&str>; 4] = [
            vec!["pattern", "validate", s(&case), "--limits", s(&lim)],
            vec![
                "pattern",
                "supervise",
                s(&case),
                "--limits",
                s(&lim),
                "--out",
                s(&p),
                "--events",
                s(&e),
            ],
            vec![
                "pattern",
                "encode",
                s(&case),
                "--limits",
                s(&lim),
                "--out",
                s(&bin),
            ],
            vec!["limits", "show", "--limits", s(&lim)],
        ];
        for args in &commands {
            assert_fails(&sc, args, &with_path);
        }
    }
    let missing = sc.input("missing.toml");
    assert_fails(
        &sc,
        &["pattern", "validate", s(&case), "--limits", s(&missing)],
        &["cannot read", "missing.toml"],
    );
}

#[test]
fn limits_show_output_parses_back_through_limits() {
    let sc = Scratch::new("cli-pattern", "limits_show");
    let defaults = run_ok(&["limits", "show"]).stdout;
    assert!(defaults.contains("[device]") && defaults.contains("[channels.default]"));
    assert!(defaults.contains("max_amplitude_mA = 100.0"), "{defaults}");
    let file = sc.write_input("defaults.toml", &defaults);
    // The printed file resolves to itself and means the defaults.
    assert_eq!(
        run_ok(&["limits", "show", "--limits", s(&file)]).stdout,
        defaults
    );
    let case = golden_dir().join("two_channels_doublets_ramps.json");
    run_ok(&["pattern", "validate", s(&case), "--limits", s(&file)]);
    assert_eq!(
        supervise_texts(&sc, &case, Some(&file)),
        supervise_texts(&sc, &case, None)
    );
    // A file with presets and per-channel overrides resolves to an equivalent file.
    let custom = sc.write_input(
        "custom.toml",
        "[device]\nmin_channel_gap_us = 250\n\n[channels.default]\nmax_amplitude_step_mA = 7.5\n\n\
         [channels.1]\nkind = \"implanted\"\nmax_amplitude_mA = 15\n",
    );
    let out = sc.out("resolved.toml");
    run_ok(&["limits", "show", "--limits", s(&custom), "--out", s(&out)]);
    let resolved_text = fs::read_to_string(&out).unwrap();
    sc.clear_out();
    assert!(
        resolved_text.contains("[channels.1]")
            && resolved_text.contains("min_channel_gap_us = 250.0")
    );
    let resolved = sc.write_input("resolved.toml", &resolved_text);
    assert_eq!(
        run_ok(&["limits", "show", "--limits", s(&resolved)]).stdout,
        resolved_text
    );
    let ramp = golden_dir().join("quadriceps_ramp_20hz.json");
    assert_eq!(
        supervise_texts(&sc, &ramp, Some(&resolved)),
        supervise_texts(&sc, &ramp, Some(&custom))
    );
    assert_ne!(
        supervise_texts(&sc, &ramp, Some(&custom)),
        supervise_texts(&sc, &ramp, None)
    );
}

/// An embedded limits section cannot switch off the device's train-length limit: a
/// shorter train break tightens to the longer one (it ends fewer trains), and survives
/// as the ramp break. Before the fix the `.bin` played 100 pulses, 5 s without a pause,
/// through a device limit of 1 s trains.
#[test]
fn embedded_limits_cannot_switch_off_the_devices_train_length_limit() {
    let sc = Scratch::new("cli-pattern", "train_break");
    let p = sc.write_input(
        "p.json",
        r#"{"format": "myostim-pattern", "version": 1, "duration_s": 5.0,
            "channels": [{"muscle": "quadriceps", "t_s": [0], "pulse_width_us": 300,
                          "amplitude_mA": 40, "frequency_Hz": 20}]}"#,
    );
    let steps = "max_amplitude_step_mA = 100\nmax_width_step_us = 420\n";
    let device = sc.write_input(
        "device.toml",
        format!("[channels.default]\nmax_train_s = 1\n{steps}"),
    );
    let embedded = sc.write_input(
        "embedded.toml",
        format!("[channels.default]\ntrain_break_ms = 1\n{steps}"),
    );
    let bin = sc.input("p.bin");
    run_ok(&[
        "pattern",
        "encode",
        s(&p),
        "--limits",
        s(&embedded),
        "--out",
        s(&bin),
    ]);
    let (plain, plain_events) = supervise_texts(&sc, &p, Some(&device));
    let (embedded_pulses, embedded_events) = supervise_texts(&sc, &bin, Some(&device));
    let pulses = |t: &str| t.lines().count() - 1;
    assert_eq!(pulses(&plain), 60, "{plain}");
    assert_eq!(embedded_pulses, plain);
    assert_eq!(embedded_events, plain_events);
    assert!(
        embedded_events.contains("train_too_long"),
        "{embedded_events}"
    );
}
