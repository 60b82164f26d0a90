//! `myostim synthesize`: runs the built binary and checks exit codes, messages and the
//! files written (or not).

use std::fs;
use std::path::PathBuf;
use std::process::Command;

const BIN: &str = env!("CARGO_BIN_EXE_myostim");

struct Scratch(PathBuf);

impl Scratch {
    fn new(test: &str) -> Self {
        let root =
            std::env::temp_dir().join(format!("myostim-synth-{}-{test}", std::process::id()));
        let _ = fs::remove_dir_all(&root);
        fs::create_dir_all(&root).unwrap();
        Scratch(root)
    }
    fn path(&self, name: &str) -> String {
        self.0.join(name).to_string_lossy().into_owned()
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

fn run(args: &[&str]) -> (Option<i32>, String, String) {
    let o = Command::new(BIN).args(args).output().unwrap();
    (
        o.status.code(),
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

#[test]
fn synthesize_quad_tracking_writes_a_pattern_the_simulator_reads_back() {
    let d = Scratch::new("quad");
    let (out, report, traj) = (d.path("p.json"), d.path("r.json"), d.path("t.csv"));
    let (code, stdout, stderr) = run(&[
        "synthesize",
        "--strategy",
        "quad-tracking",
        "--model",
        "default",
        "--samples",
        "10",
        "--out",
        &out,
        "--report",
        &report,
        "--trajectory",
        &traj,
    ]);
    assert_eq!(code, Some(0), "{stdout}\n{stderr}");
    assert!(
        stderr.is_empty(),
        "stderr is not a terminal: no progress, {stderr}"
    );
    assert!(
        stdout.contains("quad-tracking: converged") && stdout.contains("0 refused"),
        "{stdout}"
    );
    let r: serde_json::Value = serde_json::from_str(&fs::read_to_string(&report).unwrap()).unwrap();
    assert_eq!(r["status"], "converged");
    assert_eq!(r["quadriceps_pulse_width_us"].as_array().unwrap().len(), 10);
    assert!(
        r["criteria"]["NRMSD_percent"].as_f64().unwrap() < 5.0,
        "{}",
        r["criteria"]
    );
    // The pattern is a valid pattern file: the simulator runs it.
    let (code, _, stderr) = run(&[
        "simulate",
        "--model",
        "default",
        "--pattern",
        &out,
        "--duration",
        "5",
        "--out",
        &d.path("sim.csv"),
    ]);
    assert_eq!(code, Some(0), "{stderr}");
    assert!(fs::read_to_string(&traj)
        .unwrap()
        .starts_with("t_s,knee_flexion_deg"));
}

#[test]
fn bad_input_fails_with_a_message_and_writes_nothing() {
    let d = Scratch::new("bad");
    let out = d.path("p.json");
    // Out of an option's range: a usage error (2) naming it; else the synthesis' (1).
    for (args, code, needle) in [
        (
            vec!["--strategy", "tracking", "--duration", "0"],
            2,
            "'--duration <DURATION>': 0 is outside (0, 60]",
        ),
        (
            vec!["--strategy", "tracking", "--weights", "1,2"],
            1,
            "weights '1,2'",
        ),
        (
            vec!["--strategy", "point-to-point", "--target-deg", "90"],
            1,
            "no movement",
        ),
        (
            vec!["--strategy", "tracking", "--samples", "0"],
            2,
            "'--samples <SAMPLES>': 0 is not in 1..=500",
        ),
    ] {
        let mut a = vec!["synthesize", "--quiet", "--out", &out];
        a.extend(args);
        let (c, _, stderr) = run(&a);
        assert_eq!(c, Some(code), "{a:?}: {stderr}");
        let start = if code == 1 { "Error: " } else { "error: " };
        assert!(
            stderr.starts_with(start) && stderr.contains(needle),
            "{a:?}: {stderr}"
        );
        assert!(!stderr.contains("panicked"));
        assert!(d.entries().is_empty(), "{:?}", d.entries());
    }
    let (code, _, stderr) = run(&["synthesize", "--strategy", "zigzag", "--out", &out]);
    assert_eq!(code, Some(2), "{stderr}");
}

#[test]
fn an_unreachable_target_is_reported_and_nothing_but_the_failure_report_is_written() {
    let d = Scratch::new("unreachable");
    let (out, report, failed) = (d.path("p.json"), d.path("r.json"), d.path("f.json"));
    let mut args = vec![
        "synthesize",
        "--quiet",
        "--strategy",
        "point-to-point",
        "--target-deg",
        "10",
        "--max-iterations",
        "15",
        "--out",
        &out,
        "--report",
        &report,
    ];
    let (code, _, stderr) = run(&args);
    assert_eq!(code, Some(1), "{stderr}");
    assert!(
        stderr.contains("ended with status") && stderr.contains("nothing written"),
        "{stderr}"
    );
    assert!(d.entries().is_empty(), "{:?}", d.entries());
    args.extend(["--report-on-failure", &failed]);
    let (code, _, stderr) = run(&args);
    assert_eq!(code, Some(1), "{stderr}");
    assert_eq!(d.entries(), vec!["f.json".to_string()]);
    let r: serde_json::Value = serde_json::from_str(&fs::read_to_string(&failed).unwrap()).unwrap();
    assert_ne!(r["status"], "converged");
}
