//! Hostile inputs, run as the built binary (and, for the option ranges, through clap's
//! introspection of the command line itself): every numeric option states its range and
//! refuses a value just outside it by name; profiles stay within the stimulator's
//! ceilings; a firmware log is checked; text from inputs never reaches a picture or the
//! terminal as control characters.

mod common;

// The command-line types themselves, for `Cli::command()` (clap types only).
#[allow(dead_code)]
#[path = "../src/cli.rs"]
mod cli;

use std::fs;

use clap::error::ErrorKind;
use clap::{Arg, Command, CommandFactory, Parser};
use common::{fails, json, repo, run, s, Scratch, PATTERN};

/// Every argument that takes a number, with the subcommand path that reaches it.
fn numeric_args(cmd: &Command, path: &[String], out: &mut Vec<(Vec<String>, Arg, bool)>) {
    for a in cmd.get_arguments() {
        let t = a.get_value_parser().type_id();
        let int = [
            std::any::TypeId::of::<u64>(),
            std::any::TypeId::of::<u32>(),
            std::any::TypeId::of::<usize>(),
        ]
        .iter()
        .any(|id| t == *id);
        if int || t == std::any::TypeId::of::<f64>() {
            out.push((path.to_vec(), a.clone(), int));
        }
    }
    for sub in cmd.get_subcommands() {
        let mut p = path.to_vec();
        p.push(sub.get_name().to_string());
        numeric_args(sub, &p, out);
    }
}

/// The interval `[a, b]` or `(a, b]` a help text states: (a, a excluded, b).
fn stated_range(help: &str) -> Option<(String, bool, String)> {
    for (i, c) in help.char_indices() {
        if c != '[' && c != '(' {
            continue;
        }
        let rest = &help[i + 1..];
        let Some(end) = rest.find(']') else { continue };
        let Some((a, b)) = rest[..end].split_once(", ") else {
            continue;
        };
        if a.parse::<f64>().is_ok() && b.parse::<f64>().is_ok() {
            return Some((a.to_string(), c == '(', b.to_string()));
        }
    }
    None
}

/// Parses a command line with clap only (nothing runs).
fn parse(path: &[String], long: &str, value: &str, repeat: usize) -> Result<(), clap::Error> {
    let mut argv = vec!["myostim".to_string()];
    argv.extend(path.iter().cloned());
    if repeat == 1 {
        argv.push(format!("--{long}={value}"));
    } else {
        // An option of several values (--orthosis-max hip knee ankle): each the same.
        argv.push(format!("--{long}"));
        argv.extend(std::iter::repeat_n(value.to_string(), repeat));
    }
    cli::Cli::try_parse_from(argv).map(|_| ())
}

#[test]
fn every_numeric_option_states_its_range_and_refuses_a_value_just_outside() {
    let mut found = Vec::new();
    let mut root = cli::Cli::command();
    root.build();
    numeric_args(&root, &[], &mut found);
    assert!(
        found.len() >= 40,
        "only {} numeric options found",
        found.len()
    );
    for (path, arg, int) in &found {
        let long = arg
            .get_long()
            .expect("every numeric option is a --long one");
        let name = format!("{} --{long}", path.join(" "));
        let help = format!(
            "{} {}",
            arg.get_help().map(|h| h.to_string()).unwrap_or_default(),
            arg.get_long_help()
                .map(|h| h.to_string())
                .unwrap_or_default()
        )
        .replace('\n', " ");
        let (lo, lo_open, hi) =
            stated_range(&help).unwrap_or_else(|| panic!("{name}: no range in its help: {help}"));
        let repeat = arg.get_num_args().map_or(1, |r| r.min_values().max(1));
        // Values just outside: below the lower bound (the bound itself when it is
        // excluded) and above the upper one.
        let outside: Vec<String> = if *int {
            let (l, h): (i128, i128) = (lo.parse().unwrap(), hi.parse().unwrap());
            vec![
                if lo_open { l } else { l - 1 }.to_string(),
                (h + 1).to_string(),
            ]
        } else {
            let (l, h): (f64, f64) = (lo.parse().unwrap(), hi.parse().unwrap());
            let d = |b: f64| b.abs().max(1.0) * 1e-9;
            vec![
                if lo_open { l } else { l - d(l) }.to_string(),
                (h + d(h)).to_string(),
                "nan".into(),
                "inf".into(),
            ]
        };
        for v in &outside {
            let e = parse(path, long, v, repeat)
                .expect_err(&format!("{name}={v} was accepted (range {help})"));
            assert!(
                matches!(
                    e.kind(),
                    ErrorKind::ValueValidation | ErrorKind::InvalidValue
                ),
                "{name}={v}: {:?} {e}",
                e.kind()
            );
            let text = e.to_string();
            assert!(text.contains(&format!("--{long}")), "{name}={v}: {text}");
            if !*int {
                let shown = format!("{}{lo}, {hi}]", if lo_open { '(' } else { '[' });
                assert!(
                    text.contains(&shown) || text.contains("not a number"),
                    "{name}={v}: {text}"
                );
            }
        }
        // The bounds themselves are accepted by the option (any other error is about
        // the rest of the command line, which is not given here).
        let mut inside = vec![hi.clone()];
        if !lo_open {
            inside.push(lo.clone());
        }
        for v in &inside {
            if let Err(e) = parse(path, long, v, repeat) {
                assert!(
                    !matches!(
                        e.kind(),
                        ErrorKind::ValueValidation | ErrorKind::InvalidValue
                    ),
                    "{name}={v} refused: {e}"
                );
            }
        }
    }
}

fn activation_csv(d: &Scratch) -> std::path::PathBuf {
    let mut text = String::from("t_s,activation\n");
    for i in 0..200 {
        let t = i as f64 * 0.001;
        text += &format!("{t},{}\n", 0.5 + 0.45 * (i as f64 * 0.05).sin());
    }
    d.write_input("act.csv", text)
}

/// The values of a CSV column.
fn column(path: &std::path::Path, name: &str) -> Vec<f64> {
    let text = fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let k = header.iter().position(|h| *h == name).unwrap();
    lines
        .map(|l| l.split(',').nth(k).unwrap().parse().unwrap())
        .collect()
}

#[test]
fn invert_profiles_stay_within_the_ceilings_and_the_limits_flagging_each_sample() {
    let d = Scratch::new("inputs", "invert");
    let input = activation_csv(&d);
    let out = d.out("pw.csv");
    // 100–1000 µs recruitment: the model asks for up to 1000 µs; 420 µs is the ceiling.
    let r = run(&[
        "invert",
        "--input",
        s(&input),
        "--out",
        s(&out),
        "--unit",
        "us",
        "--threshold",
        "100",
        "--saturation",
        "1000",
        "--frequency-hz",
        "30",
    ]);
    assert_eq!(r.code, Some(0), "{r:?}");
    let pw = column(&out, "pulse_width_us");
    let limited = column(&out, "limited");
    assert!(pw.iter().all(|w| *w <= 420.0), "{pw:?}");
    let n = limited.iter().filter(|l| **l == 1.0).count();
    assert!(n > 0);
    for (w, l) in pw.iter().zip(&limited) {
        assert_eq!(*l == 1.0, *w == 420.0, "{w} {l}");
    }
    assert!(
        r.stderr.contains(&format!(
            "warning: {n} sample(s) asked for more than 420 µs"
        )),
        "{}",
        r.stderr
    );
    // Amplitudes, with limits of 50 mA: held to 50 mA, counted in the JSON.
    let limits = d.write_input("l.toml", "[channels.default]\nmax_amplitude_mA = 50\n");
    let out = d.out("ma.csv");
    let r = run(&[
        "invert",
        "--input",
        s(&input),
        "--out",
        s(&out),
        "--threshold",
        "100",
        "--saturation",
        "500",
        "--frequency-hz",
        "40",
        "--limits",
        s(&limits),
        "--json",
    ]);
    assert_eq!(r.code, Some(0), "{r:?}");
    let ma = column(&out, "amplitude_mA");
    assert!(ma.iter().all(|a| *a <= 50.0), "{ma:?}");
    let v = json(&r.stdout);
    assert_eq!(v["ceiling"], 50.0);
    assert_eq!(
        v["limited"].as_u64().unwrap() as usize,
        column(&out, "limited")
            .iter()
            .filter(|l| **l == 1.0)
            .count()
    );
    // A fixed intensity above the ceiling is an error naming it.
    fails(
        &[
            "invert",
            "--input",
            s(&input),
            "--out",
            s(&d.out("f.csv")),
            "--intensity",
            "200",
        ],
        &["fixed intensity = 200 mA is outside (0, 130] mA"],
    );
    assert!(!d.out("f.csv").exists());
}

#[test]
fn coactuate_fes_profiles_stay_within_the_ceiling() {
    let d = Scratch::new("inputs", "coact");
    let out = d.out("co");
    let r = run(&[
        "coactuate",
        "--data",
        &repo("data/gait2392_walk"),
        "--out",
        s(&out),
        "--frequency-hz",
        "40",
        "--threshold",
        "20",
        "--saturation",
        "600",
        "--json",
    ]);
    assert_eq!(r.code, Some(0), "{r:?}");
    let text = fs::read_to_string(out.join("fes.csv")).unwrap();
    let mut peak: f64 = 0.0;
    for line in text.lines().skip(1) {
        for x in line.split(',').skip(1).filter(|x| !x.is_empty()) {
            peak = peak.max(x.parse().unwrap());
        }
    }
    assert!(peak <= 130.0, "{peak} mA in fes.csv");
    let v = json(&r.stdout);
    assert_eq!(v["fes_ceiling"], 130.0);
    let limited: u64 = v["muscles"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| m["fes_limited"].as_u64().unwrap())
        .sum();
    assert!(limited > 0, "{v}");
    assert!(r
        .stderr
        .contains("FES sample(s) asked for more than 130 mA"));
}

#[test]
fn sizes_durations_and_steps_are_bounded_before_any_work() {
    let d = Scratch::new("inputs", "bounds");
    let pulses = d.write_input("p.csv", "t_s,pulse_width_us\n0,200\n0.025,200\n0.05,200\n");
    let out = d.out("d.csv");
    let ding = |extra: &[&str]| {
        let mut a = vec![
            "muscle",
            "ding",
            "--pulses",
            s(&pulses),
            "--model",
            "ding2007",
            "--out",
            s(&out),
        ];
        a.extend_from_slice(extra);
        run(&a)
    };
    for (extra, needle) in [
        (&["--duration-s", "1e308"][..], "--duration-s"),
        (&["--duration-s", "1", "--dt-s", "1e-320"][..], "--dt-s"),
        (&["--duration-s", "1e6"][..], "--duration-s"),
        (&["--duration-s", "1", "--dt-s", "1e-9"][..], "--dt-s"),
    ] {
        let r = ding(extra);
        assert_eq!(r.code, Some(2), "{extra:?}: {r:?}");
        assert!(r.stderr.contains(needle), "{extra:?}: {}", r.stderr);
        assert!(!r.stderr.contains("panicked"), "{}", r.stderr);
    }
    // In range each, but 8·10^7 output times together: refused before allocating.
    let r = ding(&["--duration-s", "80000", "--dt-s", "0.001"]);
    assert_eq!(r.code, Some(1), "{r:?}");
    assert!(
        r.stderr.contains("duration_s = 80000 with dt_s = 0.001")
            && r.stderr.contains("maximum of 10000000"),
        "{}",
        r.stderr
    );
    assert!(!out.exists());
    let r = run(&[
        "muscle",
        "simulate",
        "--input",
        s(&pulses),
        "--out",
        s(&out),
        "--max-isometric-force-n",
        "1000",
        "--optimal-fiber-length-m",
        "1e-320",
        "--tendon-slack-length-m",
        "0.2",
        "--max-substep-s",
        "1e-320",
    ]);
    assert_eq!(r.code, Some(2), "{r:?}");
    assert!(r.stderr.contains("--optimal-fiber-length-m") || r.stderr.contains("--max-substep-s"));
    // The knee simulation: an hour at most, 10^7 rows at most.
    let r = run(&[
        "simulate",
        "--pattern",
        &repo(PATTERN),
        "--duration",
        "1e308",
        "--out",
        s(&out),
    ]);
    assert_eq!(r.code, Some(2), "{r:?}");
    assert!(r.stderr.contains("--duration"), "{}", r.stderr);
    let r = run(&[
        "simulate",
        "--pattern",
        &repo(PATTERN),
        "--initial-angle-deg",
        "1e308",
        "--duration",
        "1",
        "--out",
        s(&out),
    ]);
    assert_eq!(r.code, Some(2), "{r:?}");
    assert!(r.stderr.contains("--initial-angle-deg"), "{}", r.stderr);
    let r = run(&[
        "identify",
        "simulate-protocol",
        "--angle-noise-deg",
        "1e308",
        "--out",
        s(&d.out("proto")),
    ]);
    assert_eq!(r.code, Some(2), "{r:?}");
    assert!(r.stderr.contains("--angle-noise-deg"), "{}", r.stderr);
    assert!(!d.out("proto").exists());
}

#[test]
fn identification_data_outside_physical_ranges_are_refused() {
    let d = Scratch::new("inputs", "ident");
    let proto = d.out("proto");
    let r = run(&["identify", "simulate-protocol", "--out", s(&proto)]);
    assert_eq!(r.code, Some(0), "{r:?}");
    let file = proto.join("passive_static.csv");
    let text = fs::read_to_string(&file).unwrap();
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    let row: Vec<&str> = lines[2].split(',').collect();
    lines[2] = format!("1e308,{}", row[1..].join(","));
    fs::write(&file, lines.join("\n") + "\n").unwrap();
    fails(
        &[
            "identify",
            "passive",
            "--data",
            s(&proto),
            "--out",
            s(&d.out("m.toml")),
        ],
        &[
            "passive_static.csv",
            "data row 2",
            "'knee_flexion_deg'",
            "is outside [-30, 180] deg",
        ],
    );
    assert!(!d.out("m.toml").exists());
}

#[test]
fn a_firmware_log_beyond_the_limits_is_refused_with_its_line() {
    let d = Scratch::new("inputs", "fw");
    let out = d.out("x.mcap");
    for (pulse, want) in [
        (
            "p,0,0,1000000000,200000,100,1000000000,200000",
            "phase width 1000000000 µs above 420 µs",
        ),
        (
            "p,0,0,100,200000,100,100,200000",
            "amplitude 200000 µA above 100000 µA",
        ),
        (
            "p,0,0,100,10000,900,100,10000",
            "interphase gap 900 µs above 200 µs",
        ),
    ] {
        let log = d.write_input(
            "fw.log",
            format!("i,channels 1,end_us 1000,tick_us 1000\n{pulse}\ns,emitted 1,outputs enabled\nq,0\n"),
        );
        fails(
            &["record", "convert-firmware", s(&log), "--out", s(&out)],
            &["fw.log", "line 2: ", want],
        );
        assert!(!out.exists());
    }
    let log = d.write_input(
        "cut.log",
        "i,channels 1,end_us 1000,tick_us 1000\np,0,0,100,10000,0,100,10000\n",
    );
    fails(
        &["record", "convert-firmware", s(&log), "--out", s(&out)],
        &["cut.log", "no 's' line"],
    );
    assert!(!out.exists());
}

#[test]
fn control_characters_never_reach_a_picture_or_the_terminal() {
    let d = Scratch::new("inputs", "ctl");
    let out = d.out("p.svg");
    // A title from the command line and a muscle name from the file (with a NUL,
    // which no command line can carry).
    let title = "a\u{1b}[31mred\u{202e}cba";
    let text = fs::read_to_string(repo(PATTERN)).unwrap();
    assert!(text.contains("\"quadriceps\""));
    let pattern = d.write_input(
        "p.json",
        text.replace("\"quadriceps\"", "\"quad\\u0000\\u001b[2Jriceps\""),
    );
    let r = run(&["plot", s(&pattern), "--out", s(&out), "--title", title]);
    assert_eq!(r.code, Some(0), "{r:?}");
    let svg = fs::read_to_string(&out).unwrap();
    for c in ['\u{1b}', '\u{0}', '\u{202e}'] {
        assert!(!svg.contains(c), "{c:?} in the SVG");
    }
    assert!(svg.contains("a\\u{1b}[31mred\\u{202e}cba"), "{svg}");
    assert!(svg.contains("quad\\u{0}\\u{1b}[2Jriceps"), "{svg}");
    // A file name with ESC and U+202E, quoted in an error: shown escaped.
    let bad = d.write_input("x\u{1b}[2J\u{202e}.json", "{not json");
    let r = run(&["pattern", "validate", s(&bad)]);
    assert_eq!(r.code, Some(1), "{r:?}");
    assert!(!r.stderr.contains('\u{1b}') && !r.stderr.contains('\u{202e}'));
    assert!(
        r.stderr.contains("x\\u{1b}[2J\\u{202e}.json"),
        "{}",
        r.stderr
    );
}

#[test]
fn a_json_pattern_not_starting_with_a_brace_is_bad_json() {
    let d = Scratch::new("inputs", "sniff");
    let p = d.write_input("p.json", "[{\"format\": \"myostim-pattern\"}]\n");
    let r = fails(&["pattern", "validate", s(&p)], &["p.json", "line 1"]);
    assert!(
        !r.stderr.contains("CRC") && !r.stderr.contains("device"),
        "{}",
        r.stderr
    );
}
