//! Integration tests of the `myostim` binary: they run the built executable and check
//! its exit codes, standard output and error, and the files it writes (or must not).

use std::collections::BTreeSet;
use std::fs;
use std::process::Command;

/// The binary under test.
mod common;

use common::{run, run_ok, s, Run, Scratch, BIN};

/// The example pattern: 20 Hz quadriceps, pulse width 42→420 µs over 1 s, held to
/// 3 s, then off until 5 s.
const PATTERN: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../examples/patterns/quadriceps_ramp_20hz.json"
);

/// The CSV header, exactly.
const HEADER: &str = "t_s,knee_flexion_deg,knee_velocity_deg_s,\
quadriceps_force_N,quadriceps_recruitment,quadriceps_torque_N_m,quadriceps_pi_c,\
quadriceps_stiffness_N_per_m,quadriceps_ce_strain,\
hamstrings_force_N,hamstrings_recruitment,hamstrings_torque_N_m,hamstrings_pi_c,\
hamstrings_stiffness_N_per_m,hamstrings_ce_strain";

/// Runs a command that must fail with `code`, checks stderr (starts with `Error:` for
/// code 1, contains every needle, no panic) and that the output directory is still
/// empty (no output file, no temporary file).
fn assert_fails(scratch: &Scratch, args: &[&str], code: i32, needles: &[&str]) -> Run {
    let r = run(args);
    assert_eq!(
        r.code,
        Some(code),
        "myostim {args:?}: wrong exit code: {r:#?}"
    );
    assert!(
        !r.stderr.contains("panicked"),
        "myostim {args:?} panicked: {}",
        r.stderr
    );
    if code == 1 {
        assert!(
            r.stderr.starts_with("Error: "),
            "myostim {args:?}: stderr does not start with 'Error: ': {}",
            r.stderr
        );
    } else {
        assert!(
            r.stderr.starts_with("error:"),
            "myostim {args:?}: usage errors are clap's 'error: …': {}",
            r.stderr
        );
    }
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

/// The arguments of a simulation of the example pattern for 5 s into `out`.
fn sim_args<'a>(model: &'a str, pattern: &'a str, out: &'a str) -> Vec<&'a str> {
    vec![
        "simulate",
        "--model",
        model,
        "--pattern",
        pattern,
        "--duration",
        "5",
        "--out",
        out,
    ]
}

/// A parsed CSV trajectory.
struct Csv {
    header: String,
    rows: Vec<Vec<f64>>,
}

impl Csv {
    fn parse(text: &str) -> Self {
        let mut lines = text.lines();
        let header = lines.next().expect("empty CSV").to_string();
        let width = header.split(',').count();
        let rows: Vec<Vec<f64>> = lines
            .enumerate()
            .map(|(i, l)| {
                let row: Vec<f64> = l
                    .split(',')
                    .map(|x| {
                        x.parse::<f64>()
                            .unwrap_or_else(|_| panic!("row {i}: {x:?} is not a number"))
                    })
                    .collect();
                assert_eq!(row.len(), width, "row {i} has {} fields: {l}", row.len());
                row
            })
            .collect();
        Csv { header, rows }
    }

    fn column(&self, name: &str) -> Vec<f64> {
        let idx = self
            .header
            .split(',')
            .position(|h| h == name)
            .unwrap_or_else(|| panic!("no column {name}"));
        self.rows.iter().map(|r| r[idx]).collect()
    }
}

/// The default model as `model show knee` prints it.
fn default_model_text() -> String {
    run_ok(&["model", "show", "knee"]).stdout
}

// ---------------------------------------------------------------------------------
// model show
// ---------------------------------------------------------------------------------

#[test]
fn model_show_knee_prints_the_model_as_toml() {
    let text = default_model_text();
    for needle in [
        "[joint]",
        "[quadriceps]",
        "[hamstrings]",
        "max_isometric_force_N",
    ] {
        assert!(text.contains(needle), "no {needle} in:\n{text}");
    }
    // Both muscle tables carry the force key, the joint table has its keys.
    assert_eq!(
        text.matches("max_isometric_force_N = ").count(),
        2,
        "{text}"
    );
    assert!(text.contains("inertia_kg_m2 = "), "{text}");
}

#[test]
fn model_show_out_writes_the_same_text_and_simulate_reads_it_back() {
    let scratch = Scratch::new("cli", "model_round_trip");
    let stdout = default_model_text();

    let model = scratch.out("knee.toml");
    let r = run_ok(&["model", "show", "knee", "--out", s(&model)]);
    assert!(r.stdout.is_empty(), "--out still printed: {}", r.stdout);
    assert_eq!(fs::read_to_string(&model).unwrap(), stdout);
    assert_eq!(scratch.out_entries(), ["knee.toml"], "temporary file left");

    let from_file = scratch.out("file.csv");
    let from_default = scratch.out("default.csv");
    run_ok(&sim_args(s(&model), PATTERN, s(&from_file)));
    run_ok(&sim_args("default", PATTERN, s(&from_default)));
    let a = fs::read(&from_file).unwrap();
    let b = fs::read(&from_default).unwrap();
    assert!(a.len() > 1000, "suspiciously small CSV");
    assert!(
        a == b,
        "the shown model, read back, does not simulate like the default"
    );

    // The file really is read: a changed force changes the trajectory.
    let weaker = scratch.write_input(
        "weaker.toml",
        stdout.replacen(
            "max_isometric_force_N = 330.0",
            "max_isometric_force_N = 200.0",
            1,
        ),
    );
    let from_weaker = scratch.out("weaker.csv");
    run_ok(&sim_args(s(&weaker), PATTERN, s(&from_weaker)));
    assert!(
        fs::read(&from_weaker).unwrap() != b,
        "a weaker quadriceps gave the same trajectory"
    );
}

#[test]
fn model_show_out_into_a_missing_directory_fails_cleanly() {
    let scratch = Scratch::new("cli", "model_show_bad_out");
    let target = scratch.out("no/such/dir/knee.toml");
    let r = assert_fails(
        &scratch,
        &["model", "show", "knee", "--out", s(&target)],
        1,
        &["cannot write", s(&target)],
    );
    assert!(r.stdout.is_empty(), "{r:#?}");
}

// ---------------------------------------------------------------------------------
// simulate: the example pattern
// ---------------------------------------------------------------------------------

#[test]
fn simulate_example_pattern_to_csv() {
    let scratch = Scratch::new("cli", "simulate_csv");
    let out = scratch.out("x.csv");
    run_ok(&sim_args("default", PATTERN, s(&out)));
    assert_eq!(scratch.out_entries(), ["x.csv"], "temporary file left");

    let csv = Csv::parse(&fs::read_to_string(&out).unwrap());
    assert_eq!(csv.header, HEADER);
    assert_eq!(
        csv.rows.len(),
        5001,
        "one row per 1 ms step, both ends included"
    );

    let t = csv.column("t_s");
    assert_eq!(t[0], 0.0);
    assert_eq!(*t.last().unwrap(), 5.0);
    for (i, w) in t.windows(2).enumerate() {
        assert!(
            (w[1] - w[0] - 0.001).abs() < 1e-9,
            "t_s not on a 1 ms grid at row {i}: {} → {}",
            w[0],
            w[1]
        );
    }

    let angle = csv.column("knee_flexion_deg");
    assert!(
        (angle[0] - 90.0).abs() < 1e-9,
        "starts at {} deg, not at rest (90)",
        angle[0]
    );
    let (i_min, min) = angle
        .iter()
        .copied()
        .enumerate()
        .fold(
            (0, f64::INFINITY),
            |m, (i, a)| if a < m.1 { (i, a) } else { m },
        );
    assert!(
        (28.0..=42.0).contains(&min),
        "most extended {min} deg, expected 28–42"
    );
    assert!(
        (0.5..3.0).contains(&t[i_min]),
        "most extended at {} s, expected while stimulated",
        t[i_min]
    );
    let last = *angle.last().unwrap();
    assert!(last > 80.0, "the leg did not fall back: {last} deg at 5 s");
    assert!(angle.iter().all(|a| a.is_finite()));

    let force = csv.column("quadriceps_force_N");
    assert!(
        force.iter().all(|&f| f >= 0.0),
        "negative quadriceps force: {:?}",
        force.iter().copied().fold(f64::INFINITY, f64::min)
    );
    assert!(
        force.iter().copied().fold(0.0, f64::max) > 50.0,
        "the quadriceps barely pulled"
    );
    // The hamstrings are not stimulated.
    assert!(csv.column("hamstrings_force_N").iter().all(|&f| f == 0.0));
}

#[test]
fn simulate_json_format_and_json_summary() {
    let scratch = Scratch::new("cli", "simulate_json");
    let csv_out = scratch.out("x.csv");
    run_ok(&sim_args("default", PATTERN, s(&csv_out)));
    let csv = Csv::parse(&fs::read_to_string(&csv_out).unwrap());

    let json_out = scratch.out("x.json");
    let mut args = sim_args("default", PATTERN, s(&json_out));
    args.extend(["--format", "json", "--json"]);
    let r = run_ok(&args);

    let v: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(&json_out).unwrap()).unwrap();
    let columns = v["columns"].as_object().expect("no columns object");
    let names: BTreeSet<&str> = columns.keys().map(String::as_str).collect();
    let expected: BTreeSet<&str> = HEADER.split(',').collect();
    assert_eq!(names, expected);
    for (name, c) in columns {
        assert_eq!(c.as_array().unwrap().len(), 5001, "column {name}");
    }
    assert_eq!(v["stats"]["steps"], 5000);
    let final_angle = v["summary"]["final_angle_deg"]
        .as_f64()
        .expect("no summary.final_angle_deg");
    // serde_json (without `float_roundtrip`) may parse the last bit differently.
    let csv_final = *csv.column("knee_flexion_deg").last().unwrap();
    assert!(
        (final_angle - csv_final).abs() <= 1e-12 * csv_final.abs(),
        "JSON and CSV disagree on the final angle: {final_angle} vs {csv_final}"
    );
    assert_eq!(
        columns["knee_flexion_deg"].as_array().unwrap()[0].as_f64(),
        Some(90.0)
    );

    // --json: the whole of stdout is one JSON summary, the same as the file's.
    let summary: serde_json::Value = serde_json::from_str(r.stdout.trim_end())
        .unwrap_or_else(|e| panic!("--json stdout is not JSON ({e}): {}", r.stdout));
    assert_eq!(summary, v["summary"]);
    assert!(summary["final_angle_deg"].as_f64().unwrap() > 80.0);
    let min = summary["min_angle_deg"].as_f64().unwrap();
    assert!((28.0..=42.0).contains(&min), "min_angle_deg {min}");
}

#[test]
fn simulate_quiet_prints_nothing() {
    let scratch = Scratch::new("cli", "simulate_quiet");
    let loud = scratch.out("loud.csv");
    let r = run_ok(&sim_args("default", PATTERN, s(&loud)));
    assert!(
        r.stdout.contains(s(&loud)),
        "without --quiet the output file is named: {}",
        r.stdout
    );

    let quiet = scratch.out("quiet.csv");
    for flag in ["--quiet", "-q"] {
        let mut args = sim_args("default", PATTERN, s(&quiet));
        args.push(flag);
        let r = run_ok(&args);
        assert_eq!(r.stdout, "", "{flag} printed something");
        assert_eq!(fs::read(&quiet).unwrap(), fs::read(&loud).unwrap());
        fs::remove_file(&quiet).unwrap();
    }
    // Global flag before the subcommand.
    let mut args = vec!["--quiet"];
    args.extend(sim_args("default", PATTERN, s(&quiet)));
    assert_eq!(run_ok(&args).stdout, "");
    assert!(quiet.exists());
}

// ---------------------------------------------------------------------------------
// simulate: bad input
// ---------------------------------------------------------------------------------

#[test]
fn model_with_unknown_key_is_refused() {
    let scratch = Scratch::new("cli", "model_unknown_key");
    let model = scratch.write_input(
        "unknown.toml",
        default_model_text().replace("[joint]\n", "[joint]\nmass_kg = 4.5\n"),
    );
    let out = scratch.out("x.csv");
    assert_fails(
        &scratch,
        &sim_args(s(&model), PATTERN, s(&out)),
        1,
        &["mass_kg", s(&model)],
    );
}

#[test]
fn model_with_nan_or_negative_value_is_refused() {
    let scratch = Scratch::new("cli", "model_bad_value");
    let text = default_model_text();
    assert!(text.contains("max_isometric_force_N = 330.0"), "{text}");
    let out = scratch.out("x.csv");
    for (name, value, shown) in [("nan", "nan", "NaN"), ("negative", "-330.0", "-330")] {
        let model = scratch.write_input(
            &format!("{name}.toml"),
            text.replacen(
                "max_isometric_force_N = 330.0",
                &format!("max_isometric_force_N = {value}"),
                1,
            ),
        );
        assert_fails(
            &scratch,
            &sim_args(s(&model), PATTERN, s(&out)),
            1,
            &[
                &format!("quadriceps.max_isometric_force_N = {shown}"),
                "(0, 10000]",
                s(&model),
            ],
        );
    }
}

#[test]
fn pattern_above_the_pulse_width_ceiling_is_refused() {
    let scratch = Scratch::new("cli", "pattern_421");
    let text = fs::read_to_string(PATTERN).unwrap();
    assert!(text.contains("378, 420, 0]"), "the example pattern changed");
    let pattern = scratch.write_input("pw421.json", text.replace("378, 420, 0]", "378, 421, 0]"));
    let out = scratch.out("x.csv");
    assert_fails(
        &scratch,
        &sim_args("default", s(&pattern), s(&out)),
        1,
        &["'quadriceps'", "sample 9", "421", "420", s(&pattern)],
    );
}

#[test]
fn pattern_shorter_than_the_duration_is_refused() {
    let scratch = Scratch::new("cli", "pattern_short");
    let text = fs::read_to_string(PATTERN).unwrap();
    assert!(
        text.contains("\"duration_s\": 5.0"),
        "the example pattern changed"
    );
    let pattern = scratch.write_input(
        "short.json",
        text.replace("\"duration_s\": 5.0", "\"duration_s\": 4.5"),
    );
    let out = scratch.out("x.csv");
    assert_fails(
        &scratch,
        &sim_args("default", s(&pattern), s(&out)),
        1,
        &["4.5 s", "5 s", "shorter"],
    );
}

#[test]
fn missing_or_unreadable_pattern_is_refused() {
    let scratch = Scratch::new("cli", "pattern_unreadable");
    let out = scratch.out("x.csv");
    let missing = scratch.input("no-such-pattern.json");
    assert_fails(
        &scratch,
        &sim_args("default", s(&missing), s(&out)),
        1,
        &["cannot read", s(&missing)],
    );
    // A directory cannot be read as a file (a permission test would not work as root).
    let dir = scratch.input("");
    let dir = dir.to_str().unwrap().trim_end_matches('/');
    assert_fails(
        &scratch,
        &sim_args("default", dir, s(&out)),
        1,
        &["cannot read", dir],
    );
}

#[test]
fn malformed_pattern_json_names_line_and_column() {
    let scratch = Scratch::new("cli", "pattern_malformed");
    // The comma after the format is missing: the parser stops at line 3, column 3.
    let pattern = scratch.write_input(
        "malformed.json",
        "{\n  \"format\": \"myostim-pattern\"\n  \"version\": 1\n}\n",
    );
    let out = scratch.out("x.csv");
    assert_fails(
        &scratch,
        &sim_args("default", s(&pattern), s(&out)),
        1,
        &["line 3 column 3", s(&pattern)],
    );
    // Truncated text is refused as well.
    let text = fs::read_to_string(PATTERN).unwrap();
    let truncated = scratch.write_input("truncated.json", &text[..text.len() / 2]);
    assert_fails(
        &scratch,
        &sim_args("default", s(&truncated), s(&out)),
        1,
        &["line ", "column ", s(&truncated)],
    );
}

#[test]
fn zero_step_is_refused() {
    let scratch = Scratch::new("cli", "step_zero");
    let out = scratch.out("x.csv");
    let mut args = sim_args("default", PATTERN, s(&out));
    args.extend(["--step-us", "0"]);
    assert_fails(
        &scratch,
        &args,
        2,
        &["'--step-us <STEP_US>'", "0 is not in 1..=20000"],
    );
}

#[test]
fn bad_settings_are_refused() {
    let scratch = Scratch::new("cli", "bad_settings");
    let out = scratch.out("x.csv");
    // Out of their ranges: usage errors naming the option and the range.
    let cases: [(&[&str], &str); 4] = [
        (&["--output-every", "0"], "'--output-every <OUTPUT_EVERY>'"),
        (
            &["--initial-angle-deg", "nan"],
            "'--initial-angle-deg <INITIAL_ANGLE_DEG>': nan is outside [0, 180]",
        ),
        (&["--duration=-1"], "-1 is outside (0, 3600]"),
        (&["--duration", "inf"], "inf is outside (0, 3600]"),
    ];
    for (extra, needle) in cases {
        let mut args = vec!["simulate", "--pattern", PATTERN, "--out", s(&out)];
        if !extra[0].starts_with("--duration") {
            args.extend(["--duration", "5"]);
        }
        args.extend(extra);
        assert_fails(&scratch, &args, 2, &[needle]);
    }
}

#[test]
fn usage_errors_exit_with_2() {
    let scratch = Scratch::new("cli", "usage_errors");
    let out = scratch.out("x.csv");
    assert_fails(&scratch, &["frobnicate"], 2, &["frobnicate"]);
    assert_fails(
        &scratch,
        &["simulate", "--pattern", PATTERN, "--out", s(&out)],
        2,
        &["--duration"],
    );
    let mut args = sim_args("default", PATTERN, s(&out));
    args.extend(["--format", "yaml"]);
    assert_fails(&scratch, &args, 2, &["yaml"]);
    let mut args = sim_args("default", PATTERN, s(&out));
    args.push("--step-us=-5");
    assert_fails(&scratch, &args, 2, &["--step-us", "-5"]);
    assert_fails(
        &scratch,
        &[
            "simulate",
            "--pattern",
            PATTERN,
            "--duration",
            "soon",
            "--out",
            s(&out),
        ],
        2,
        &["soon", "--duration"],
    );
    // No arguments at all: clap prints the help on stderr and exits with 2.
    let r = run(&[]);
    assert_eq!(r.code, Some(2), "{r:#?}");
    assert!(r.stderr.contains("Usage: myostim"), "{}", r.stderr);
    assert!(r.stdout.is_empty(), "{}", r.stdout);
}

#[test]
fn failed_run_leaves_an_existing_output_unchanged() {
    let scratch = Scratch::new("cli", "keep_old_output");
    let text = fs::read_to_string(PATTERN).unwrap();
    let bad_pattern =
        scratch.write_input("pw421.json", text.replace("378, 420, 0]", "378, 421, 0]"));
    let bad_model = scratch.write_input(
        "unknown.toml",
        default_model_text().replace("[joint]\n", "[joint]\nmass_kg = 4.5\n"),
    );
    let out = scratch.out("x.csv");
    let old = "old content\nthat must survive\n";
    fs::write(&out, old).unwrap();

    let pattern_args = sim_args("default", s(&bad_pattern), s(&out));
    let model_args = sim_args(s(&bad_model), PATTERN, s(&out));
    let mut step_args = sim_args("default", PATTERN, s(&out));
    step_args.extend(["--step-us", "0"]);
    let mut json_args = sim_args("default", s(&bad_pattern), s(&out));
    json_args.extend(["--format", "json"]);
    for (args, code) in [
        (pattern_args, 1),
        (model_args, 1),
        (step_args, 2),
        (json_args, 1),
    ] {
        let r = run(&args);
        assert_eq!(r.code, Some(code), "{args:?}: {r:#?}");
        let start = if code == 1 { "Error: " } else { "error: " };
        assert!(r.stderr.starts_with(start), "{}", r.stderr);
        assert!(!r.stderr.contains("panicked"), "{}", r.stderr);
        assert_eq!(
            fs::read_to_string(&out).unwrap(),
            old,
            "{args:?} touched it"
        );
        assert_eq!(scratch.out_entries(), ["x.csv"], "{args:?} left files");
    }
}

#[test]
fn unwritable_output_fails_without_leftovers() {
    let scratch = Scratch::new("cli", "unwritable_output");
    // The output path is a directory: the rename over it must fail.
    let dir = scratch.out("taken");
    fs::create_dir(&dir).unwrap();
    let r = run(&sim_args("default", PATTERN, s(&dir)));
    assert_eq!(r.code, Some(1), "{r:#?}");
    assert!(r.stderr.starts_with("Error: "), "{}", r.stderr);
    assert!(r.stderr.contains(s(&dir)), "{}", r.stderr);
    assert!(!r.stderr.contains("panicked"), "{}", r.stderr);
    assert!(r.stdout.is_empty(), "reported success: {}", r.stdout);
    assert_eq!(scratch.out_entries(), ["taken"], "temporary file left");
    assert_eq!(fs::read_dir(&dir).unwrap().count(), 0);

    // A missing parent directory.
    let missing = scratch.out("no/such/dir/x.csv");
    let r = run(&sim_args("default", PATTERN, s(&missing)));
    assert_eq!(r.code, Some(1), "{r:#?}");
    assert!(r.stderr.contains(s(&missing)), "{}", r.stderr);
    assert_eq!(scratch.out_entries(), ["taken"]);
}

#[test]
fn error_messages_do_not_repeat_themselves() {
    // anyhow's `{:#}` prints the source chain; a message that already embeds its source
    // must not be followed by the same text again.
    let scratch = Scratch::new("cli", "no_repeats");
    let out = scratch.out("x.csv");
    let missing = scratch.input("no-such-pattern.json");
    let neg = scratch.write_input(
        "neg.toml",
        default_model_text().replacen(
            "max_isometric_force_N = 330.0",
            "max_isometric_force_N = -330.0",
            1,
        ),
    );
    let text = fs::read_to_string(PATTERN).unwrap();
    let pw = scratch.write_input("pw421.json", text.replace("378, 420, 0]", "378, 421, 0]"));
    for (args, phrase) in [
        (sim_args("default", s(&missing), s(&out)), "(os error 2)"),
        (
            sim_args(s(&neg), PATTERN, s(&out)),
            "is outside the allowed range",
        ),
        (sim_args("default", s(&pw), s(&out)), "above the ceiling"),
    ] {
        let r = assert_fails(&scratch, &args, 1, &[phrase]);
        assert_eq!(
            r.stderr.matches(phrase).count(),
            1,
            "the message repeats itself: {}",
            r.stderr
        );
    }
}

// ---------------------------------------------------------------------------------
// help
// ---------------------------------------------------------------------------------

#[test]
fn top_level_help_lists_commands_and_exit_codes() {
    let r = run_ok(&["--help"]);
    assert!(r.stdout.contains("simulate"), "{}", r.stdout);
    assert!(r.stdout.contains("model"), "{}", r.stdout);
    assert!(
        r.stdout.to_lowercase().contains("exit code"),
        "`myostim --help` does not document the exit codes:\n{}",
        r.stdout
    );
}

#[test]
fn simulate_help_documents_options_and_exit_codes() {
    let r = run_ok(&["simulate", "--help"]);
    for opt in ["--pattern", "--duration", "--out", "--model", "--format"] {
        assert!(r.stdout.contains(opt), "no {opt} in:\n{}", r.stdout);
    }
    assert!(
        r.stdout.to_lowercase().contains("exit code"),
        "`myostim simulate --help` does not document the exit codes:\n{}",
        r.stdout
    );
}

/// A reader that closes the pipe before the output is written (`myostim … | head`):
/// no panic report, the shell's SIGPIPE status 141, for every command that prints.
#[test]
fn a_closed_stdout_is_not_a_panic() {
    for args in [
        &["model", "show", "knee"][..],
        &["limits", "show"][..],
        &["--help"][..],
    ] {
        let (reader, writer) = std::io::pipe().unwrap();
        drop(reader);
        let out = Command::new(BIN)
            .args(args)
            .stdout(writer)
            .stderr(std::process::Stdio::piped())
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!stderr.contains("panicked"), "{args:?}: {stderr}");
        assert!(
            out.status.code() == Some(141) || out.status.success(),
            "{args:?}: {:?}",
            out.status
        );
    }
}
