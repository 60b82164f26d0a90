//! Integration tests of `myostim plot`: every input kind (trajectory, pattern, pulse
//! list, OpenSim table, synthesis reports, co-actuation directories of a cycle and of a
//! fatigue run) drawn as PNG and SVG; the files are checked (PNG chunks from IHDR to
//! IEND, decoded, not blank; SVG text with the expected labels); the synthesis report's
//! `series`; errors name the problem and leave no file.

use std::fs;
use std::path::{Path, PathBuf};

mod common;

use common::{
    fails, json, repo, run_ok as ok, s, simulate_recorded as simulate, simulate_to,
    supervise_clamped_triplets, Scratch, PATTERN,
};

/// Checks a PNG file's structure (signature, IHDR first, IEND last, chunk lengths that
/// add up), decodes it, and returns its size and the number of pixels that are neither
/// white nor grey (the coloured lines and bars).
fn png_check(bytes: &[u8]) -> ((u32, u32), usize) {
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "not a PNG");
    let be = |i: usize| u32::from_be_bytes([bytes[i], bytes[i + 1], bytes[i + 2], bytes[i + 3]]);
    let mut at = 8;
    let mut kinds = Vec::new();
    while at + 12 <= bytes.len() {
        let len = be(at) as usize;
        kinds.push(String::from_utf8_lossy(&bytes[at + 4..at + 8]).into_owned());
        at += 12 + len;
    }
    assert_eq!(at, bytes.len(), "chunks do not add up to the file");
    assert_eq!(kinds.first().map(String::as_str), Some("IHDR"));
    assert_eq!(kinds.last().map(String::as_str), Some("IEND"));
    assert!(kinds.iter().any(|k| k == "IDAT"));
    let size = (be(16), be(20));
    let mut r = png::Decoder::new(std::io::Cursor::new(bytes))
        .read_info()
        .unwrap();
    let mut buf = vec![0; r.output_buffer_size()];
    let info = r.next_frame(&mut buf).unwrap();
    assert_eq!((info.width, info.height), size);
    let coloured = buf[..info.buffer_size()]
        .chunks(3)
        .filter(|p| {
            let (hi, lo) = (p.iter().max().unwrap(), p.iter().min().unwrap());
            hi - lo > 60
        })
        .count();
    (size, coloured)
}

fn check_svg(text: &str, needles: &[&str]) {
    assert!(
        text.starts_with("<svg") && text.trim_end().ends_with("</svg>"),
        "not an SVG"
    );
    assert!(text.matches("<polyline").count() + text.matches("<circle").count() >= 3);
    for n in needles {
        assert!(
            text.contains(&format!("{n}\n</text>")),
            "{n:?} not a text of the SVG"
        );
    }
}

/// Draws `inputs` as PNG and SVG; checks both; returns the `--json` summary and the
/// SVG text.
fn draw(
    d: &Scratch,
    name: &str,
    inputs: &[&str],
    extra: &[&str],
    kind: &str,
) -> (serde_json::Value, String) {
    let png = d.out(&format!("{name}.png"));
    let svg = d.out(&format!("{name}.svg"));
    let mut args = vec!["plot"];
    args.extend_from_slice(inputs);
    args.extend_from_slice(extra);
    let mut a = args.clone();
    a.extend(["--out", s(&png), "--json"]);
    let j = json(&ok(&a).stdout);
    assert_eq!(j["kind"], kind, "{inputs:?}");
    let bytes = fs::read(&png).unwrap();
    let ((w, h), coloured) = png_check(&bytes);
    assert!(w >= 1000 && h >= 320, "{name}: {w}x{h}");
    assert!(coloured > 3000, "{name}: {coloured} coloured pixels");
    let mut a = args;
    a.extend(["--out", s(&svg)]);
    let r = ok(&a);
    assert!(r.stdout.contains(&format!("drew {kind} ")), "{}", r.stdout);
    (j, fs::read_to_string(&svg).unwrap())
}

#[test]
fn plot_draws_trajectories_patterns_pulses_and_opensim_tables() {
    let d = Scratch::new("plot", "basic");
    let (csv, _) = simulate(&d, &["--quiet"]);
    // A trajectory in JSON, with a reference column added.
    let tj = d.out("t.json");
    simulate_to(&tj, &["--format", "json", "-q"]);
    let pattern = repo(PATTERN);
    let mut v = json(&fs::read_to_string(&tj).unwrap());
    let n = v["columns"]["t_s"].as_array().unwrap().len();
    v["columns"]["reference_knee_flexion_deg"] = serde_json::json!(vec![40.0; n]);
    fs::write(&tj, v.to_string()).unwrap();
    let pulses = d.out("p.csv");
    supervise_clamped_triplets(&pulses, &["-q"]);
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
        let (j, _) = draw(&d, &format!("{i}"), &[input], &[], kind);
        assert_eq!(j["panels"].as_array().unwrap().len(), *panels, "{input}");
        let bytes = fs::read(d.out(&format!("{i}.png"))).unwrap();
        assert_eq!(
            png_check(&bytes).0,
            (1000, 60 + 260 * *panels as u32),
            "{input}"
        );
        let svg = d.out(&format!("{i}t.svg"));
        ok(&["plot", input, "--out", s(&svg), "--title", "my title"]);
        let text = fs::read_to_string(&svg).unwrap();
        check_svg(&text, needles);
        check_svg(&text, &["my title"]);
    }
}

/// `short` of the plot module: 4 significant digits.
fn short(x: f64) -> String {
    if x == 0.0 {
        return "0".into();
    }
    let digits = (3 - x.abs().log10().floor() as i32).clamp(0, 6) as usize;
    format!("{x:.digits$}")
}

fn synthesize(d: &Scratch, strategy: &str) -> (PathBuf, PathBuf) {
    let report = d.out(&format!("{strategy}.report.json"));
    let traj = d.out(&format!("{strategy}.csv"));
    ok(&[
        "synthesize",
        "--strategy",
        strategy,
        "--out",
        s(&d.out(&format!("{strategy}.pattern.json"))),
        "--report",
        s(&report),
        "--trajectory",
        s(&traj),
        "-q",
    ]);
    (report, traj)
}

#[test]
fn a_synthesis_report_has_its_series_and_is_drawn() {
    let d = Scratch::new("plot", "synth");
    let (report, traj) = synthesize(&d, "tracking");
    let (p2p, _) = synthesize(&d, "point-to-point");
    let r = json(&fs::read_to_string(&report).unwrap());
    let series = &r["series"];
    let col = |name: &str| -> Vec<f64> {
        series[name]
            .as_array()
            .unwrap_or_else(|| panic!("series.{name}"))
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect()
    };
    // The series are rows of the 1 ms trajectory, every `every_rows`-th and the last.
    let every = series["every_rows"].as_u64().unwrap() as usize;
    let t = col("t_s");
    assert_eq!(t.len(), 1001);
    let text = fs::read_to_string(&traj).unwrap();
    let mut lines = text.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    let at = |name: &str| head.iter().position(|h| *h == name).unwrap();
    let angle = col("knee_flexion_deg");
    for (k, (&tk, &ak)) in t.iter().zip(&angle).enumerate() {
        let row = &rows[(k * every).min(rows.len() - 1)];
        assert_eq!(tk, row[at("t_s")]);
        assert_eq!(ak, row[at("knee_flexion_deg")], "row {k}");
    }
    assert_eq!(*t.last().unwrap(), 5.0);
    // Pulse widths: the pattern's sample (0.25 s each) that holds at t.
    let widths: Vec<f64> = r["quadriceps_pulse_width_us"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    for (tk, wk) in t.iter().zip(col("quadriceps_pulse_width_us")) {
        let j = ((tk / 0.25 + 1e-9).floor() as usize).min(widths.len() - 1);
        assert_eq!(wk, widths[j], "at {tk} s");
    }
    // R_co in 0–1; its mean over the rows within 0.01 of the criterion (every row).
    let rco = col("R_co");
    assert!(rco.iter().all(|x| (0.0..=1.0).contains(x)));
    let mean = rco.iter().sum::<f64>() / rco.len() as f64;
    let want = r["criteria"]["mean_R_co"].as_f64().unwrap();
    assert!((mean - want).abs() < 0.01, "{mean} vs {want}");
    // The reference: the quintic from the rest angle to the target (45°).
    let reference = col("reference_knee_flexion_deg");
    assert!((reference.last().unwrap() - 45.0).abs() < 1e-9);
    let rms = (angle
        .iter()
        .zip(&reference)
        .map(|(a, b)| (a - b) * (a - b))
        .sum::<f64>()
        / angle.len() as f64)
        .sqrt();
    let want = r["criteria"]["rms_error_deg"].as_f64().unwrap();
    assert!(
        (rms - want).abs() < 0.05 * want.max(0.01),
        "{rms} vs {want}"
    );
    // Strategy 3 tracks no reference.
    let r3 = json(&fs::read_to_string(&p2p).unwrap());
    assert!(r3["series"]["reference_knee_flexion_deg"].is_null());

    // One report: criteria table, angle and reference, R_co, torques, widths.
    let (j, svg) = draw(&d, "one", &[s(&report)], &[], "synthesis");
    let labels: Vec<&str> = j["panels"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["y_label"].as_str().unwrap())
        .collect();
    assert_eq!(
        labels,
        [
            "",
            "knee flexion (deg)",
            "co-contraction R_co (0–1)",
            "muscle torque (N·m)",
            "pulse width (µs)"
        ]
    );
    let c = &r["criteria"];
    let e_art = short(c["E_art_W"].as_f64().unwrap());
    let nrmsd = short(c["NRMSD_percent"].as_f64().unwrap());
    check_svg(
        &svg,
        &[
            "criteria (paper 1 eqs. 15–17, 19)",
            "tracking",
            "converged",
            &e_art,
            &nrmsd,
            "reference",
            "R_co",
            "hamstrings",
        ],
    );
    // Several: side by side (paper 1 Fig. 5).
    let (j, svg) = draw(
        &d,
        "cmp",
        &[s(&report), s(&p2p)],
        &["--title", "two"],
        "synthesis",
    );
    assert_eq!(j["inputs"].as_array().unwrap().len(), 2);
    check_svg(
        &svg,
        &[
            "two",
            "co-contraction rate (Fig. 5a)",
            "energetic criteria, normalised (Fig. 5b)",
            "E_art / max",
            "E_mus / max",
            "point-to-point",
            "1.00",
        ],
    );
}

fn coactuate(d: &Scratch, name: &str, extra: &[&str]) -> PathBuf {
    let dir = d.out(name);
    let data = repo("data/gait2392_walk");
    let mut args = vec!["coactuate", "--data", &data, "--out", s(&dir), "-q"];
    args.extend_from_slice(extra);
    let r = common::run(&args);
    assert_eq!(r.code, Some(0), "{r:?}");
    dir
}

#[test]
fn a_coactuation_result_is_drawn_from_its_directory() {
    let d = Scratch::new("plot", "coact");
    let cycle = coactuate(&d, "cycle", &[]);
    let summary = json(&fs::read_to_string(cycle.join("summary.json")).unwrap());
    let muscles: Vec<&str> = summary["muscles"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| m["muscle"].as_str().unwrap())
        .collect();
    let (j, svg) = draw(&d, "cycle", &[s(&cycle)], &[], "coactuation");
    // 3 joints, a key, a table, an activation and an FES panel per muscle.
    assert_eq!(j["panels"].as_array().unwrap().len(), 5 + 2 * muscles.len());
    let share = summary["joints"][1]["orthosis_share"].as_f64().unwrap();
    check_svg(
        &svg,
        &[
            "hip flexion torque (Fig. 3)",
            "knee torque (Fig. 3)",
            "ankle torque (Fig. 3)",
            "joint moment",
            "orthosis",
            "gait cycle (%)",
            &format!("{} activation", muscles[0]),
            &format!("{} FES profile (Fig. 5)", muscles[muscles.len() - 1]),
            "FES (mA)",
            &format!("{:.1} %", 100.0 * share),
        ],
    );
    // The summary file names the directory too.
    let (j, _) = draw(
        &d,
        "cycle2",
        &[s(&cycle.join("summary.json"))],
        &[],
        "coactuation",
    );
    assert_eq!(j["panels"].as_array().unwrap().len(), 5 + 2 * muscles.len());

    let fatigue = coactuate(
        &d,
        "fatigue",
        &["--fatigue", "exponential", "--duration", "20"],
    );
    let (j, svg) = draw(&d, "fatigue", &[s(&fatigue)], &[], "coactuation-fatigue");
    // Share, means, table, 3 joints, key, an FES panel per muscle.
    assert_eq!(j["panels"].as_array().unwrap().len(), 7 + muscles.len());
    let fs_ = json(&fs::read_to_string(fatigue.join("fatigue_summary.json")).unwrap());
    let cycles = fs_["cycles"].as_u64().unwrap();
    let period = fs_["period_s"].as_f64().unwrap();
    let last = format!("t = {:.0} s", (cycles - 1) as f64 * period);
    check_svg(
        &svg,
        &[
            "orthosis share of the torque, per cycle",
            "ψ (fatigue)",
            "time (s)",
            &format!("{} FES profile", muscles[0]),
            "t = 0 s",
            &last,
            &format!("muscles, {last}"),
            &cycles.to_string(),
        ],
    );
    // A directory with both runs: --kind chooses.
    for f in fs::read_dir(&fatigue).unwrap() {
        let f = f.unwrap().path();
        fs::copy(&f, cycle.join(f.file_name().unwrap())).unwrap();
    }
    let out = d.out("both.png");
    fails(
        &["plot", s(&cycle), "--out", s(&out)],
        &["cycle", "both a cycle run", "--kind coactuation-fatigue"],
    );
    assert!(!out.exists());
    draw(
        &d,
        "both",
        &[s(&cycle)],
        &["--kind", "coactuation-fatigue"],
        "coactuation-fatigue",
    );
    draw(
        &d,
        "both2",
        &[s(&cycle)],
        &["--kind", "coactuation"],
        "coactuation",
    );
}

#[test]
fn plot_errors_name_the_problem_and_leave_nothing() {
    let d = Scratch::new("plot", "bad");
    let pattern = repo(PATTERN);
    fails(
        &["plot", &pattern, "--out", s(&d.out("x.jpg"))],
        &["x.jpg", ".png or .svg"],
    );
    let junk = d.write_input("junk.txt", "a,b\n1,2\n");
    fails(
        &["plot", s(&junk), "--out", s(&d.out("x.png"))],
        &["junk.txt", "cannot tell what to plot"],
    );
    let bad = d.write_input("bad.csv", "t_s,knee_flexion_deg\n0,1\n0.1,oops\n");
    fails(
        &["plot", s(&bad), "--out", s(&d.out("x.png"))],
        &[
            "bad.csv",
            "line 3, column 2 ('knee_flexion_deg'): 'oops' is not a number",
        ],
    );
    let nok = d.write_input("noknee.csv", "t_s,x\n0,1\n");
    fails(
        &["plot", s(&nok), "--out", s(&d.out("x.svg"))],
        &["without a 'knee_flexion_deg' column"],
    );
    // A report without its series (an older myostim), or with a broken one.
    let old = d.write_input(
        "old.json",
        r#"{"strategy": "tracking", "status": "converged", "criteria": {"E_art_W": 1, "E_mus": 1, "mean_R_co": 0, "max_R_co": 0, "final_angle_deg": 45}}"#,
    );
    fails(
        &["plot", s(&old), "--out", s(&d.out("x.png"))],
        &["old.json", "without 'series'", "synthesize --report"],
    );
    let short_series = d.write_input(
        "short.json",
        r#"{"strategy": "tracking", "status": "converged", "criteria": {"E_art_W": 1, "E_mus": 1, "mean_R_co": 0, "max_R_co": 0, "final_angle_deg": 45}, "series": {"t_s": [0, 1], "knee_flexion_deg": [1], "R_co": [0, 0]}}"#,
    );
    fails(
        &["plot", s(&short_series), "--out", s(&d.out("x.png"))],
        &[
            "short.json",
            "series.knee_flexion_deg: 1 values, series.t_s has 2",
        ],
    );
    // Several inputs must all be reports.
    let tiny = d.write_input(
        "tiny.json",
        r#"{"strategy": "tracking", "status": "converged", "criteria": {"E_art_W": 1, "E_mus": 1, "mean_R_co": 0, "max_R_co": 0, "final_angle_deg": 45}, "series": {"t_s": [0, 1], "knee_flexion_deg": [1, 2], "R_co": [0, 0]}}"#,
    );
    ok(&["plot", s(&tiny), "--out", s(&d.out("tiny.svg")), "-q"]);
    fs::remove_file(d.out("tiny.svg")).unwrap();
    fails(
        &["plot", s(&tiny), &pattern, "--out", s(&d.out("x.png"))],
        &["quadriceps_ramp_20hz.json", "without 'criteria'"],
    );
    // A co-actuation kind needs a directory; a directory needs its files.
    fails(
        &[
            "plot",
            &pattern,
            "--kind",
            "coactuation",
            "--out",
            s(&d.out("x.png")),
        ],
        &["a co-actuation result is a directory"],
    );
    let dir = coactuate(&d, "c", &[]);
    fs::remove_file(dir.join("activations.csv")).unwrap();
    fails(
        &["plot", s(&dir), "--out", s(&d.out("x.png"))],
        &["cannot read", "activations.csv"],
    );
    fs::remove_file(dir.join("summary.json")).unwrap();
    fails(
        &["plot", s(&dir), "--out", s(&d.out("x.png"))],
        &["not a co-actuation result"],
    );
    let left: Vec<String> = d.out_entries().into_iter().filter(|e| e != "c").collect();
    assert!(left.is_empty(), "{left:?}");
}

#[test]
fn help_lists_the_kinds() {
    let r = ok(&["plot", "--help"]);
    for k in ["synthesis", "coactuation", "coactuation-fatigue", "--kind"] {
        assert!(r.stdout.contains(k), "{k}: {}", r.stdout);
    }
    let _ = Path::new(".");
}
