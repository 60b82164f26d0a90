//! `myostim coactuate`, run as the built binary on data/gait2392_walk: outputs,
//! their consistency (torque equality from the written CSVs), infeasible frames
//! reported, exit codes and no output on a failed run.

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const BIN: &str = env!("CARGO_BIN_EXE_myostim");

fn data() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../data/gait2392_walk")
}

fn scratch(test: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("myostim-coact-cli-{}-{test}", std::process::id()));
    let _ = fs::remove_dir_all(&d);
    d
}

fn run(args: &[&str]) -> Output {
    Command::new(BIN).args(args).output().unwrap()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// CSV with empty fields as NaN.
fn read_csv(p: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = fs::read_to_string(p).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines
        .map(|l| {
            l.split(',')
                .map(|x| {
                    if x.is_empty() {
                        f64::NAN
                    } else {
                        x.parse().unwrap()
                    }
                })
                .collect()
        })
        .collect();
    (header, rows)
}

#[test]
fn one_cycle_writes_consistent_tables_and_a_summary() {
    let out = scratch("cycle");
    let o = run(&[
        "coactuate",
        "--data",
        s(&data()),
        "--cost",
        "cf3",
        "--out",
        s(&out),
        "--json",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let summary: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(summary["cost"], "cf3");
    assert_eq!(summary["frames"], 101);
    assert_eq!(summary["solved"], 101);
    assert!(summary["max_equality_residual_Nm"].as_f64().unwrap() <= 1e-6);
    let file: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(file, summary);
    // The torque equality from the written files: forces × moment arms + orthosis.
    let (fh, forces) = read_csv(&out.join("forces.csv"));
    let (oh, orth) = read_csv(&out.join("orthosis.csv"));
    let (_, act) = read_csv(&out.join("activations.csv"));
    let (_, fes) = read_csv(&out.join("fes.csv"));
    assert_eq!(forces.len(), 101);
    assert_eq!(fh.len(), 3 + 15);
    assert!(oh.contains(&"knee_angle_r_orthosis_Nm".to_string()));
    let kin = fs::read_to_string(data().join("muscle_kinematics.csv")).unwrap();
    let mut muscle_nm = vec![[0.0f64; 3]; 101];
    for l in kin.lines().skip(1) {
        let f: Vec<&str> = l.split(',').collect();
        let i: usize = f[0].parse().unwrap();
        let c = fh.iter().position(|h| *h == format!("{}_N", f[3])).unwrap();
        for k in 0..3 {
            muscle_nm[i][k] += f[6 + k].parse::<f64>().unwrap() * forces[i][c];
        }
    }
    for i in 0..101 {
        for k in 0..3 {
            let t = orth[i][3 + 3 * k];
            let to = orth[i][4 + 3 * k];
            assert!(
                (muscle_nm[i][k] + to - t).abs() < 1e-6,
                "frame {i} joint {k}"
            );
            assert!((orth[i][5 + 3 * k] - muscle_nm[i][k]).abs() < 1e-6);
        }
        assert!(act[i][3..].iter().all(|a| (0.0..=1.0).contains(a)));
        assert!(fes[i][1..16].iter().all(|u| (20.0..=60.0).contains(u)));
    }
    fs::remove_dir_all(&out).unwrap();
}

#[test]
fn strict_force_model_reports_infeasible_frames_and_can_fail_on_them() {
    let out = scratch("strict");
    let dir = data();
    let args = [
        "coactuate",
        "--data",
        s(&dir),
        "--force-model",
        "strict",
        "--out",
        s(&out),
    ];
    let o = run(&args);
    assert!(o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("frame(s) have no solution"), "{err}");
    let (_, act) = read_csv(&out.join("activations.csv"));
    let infeasible: Vec<usize> = (0..101).filter(|&i| act[i][2] == 2.0).collect();
    assert!(!infeasible.is_empty());
    for &i in &infeasible {
        assert!(
            act[i][3..].iter().all(|a| a.is_nan()),
            "frame {i} has values"
        );
    }
    let summary: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let listed: Vec<usize> = summary["infeasible_frames"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_u64().unwrap() as usize)
        .collect();
    assert_eq!(listed, infeasible);
    let mut strict = args.to_vec();
    strict.push("--fail-on-infeasible");
    let o = run(&strict);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--fail-on-infeasible"));
    fs::remove_dir_all(&out).unwrap();
}

#[test]
fn fatigue_run_writes_its_history() {
    let out = scratch("fatigue");
    let o = run(&[
        "coactuate",
        "--data",
        s(&data()),
        "--fatigue",
        "riener",
        "--duration",
        "5",
        "--out",
        s(&out),
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (h, cycles) = read_csv(&out.join("fatigue_cycles.csv"));
    assert_eq!(cycles.len(), 5);
    assert!(h.contains(&"ankle_angle_r_orthosis_share".to_string()));
    let (_, psi) = read_csv(&out.join("fatigue_psi.csv"));
    assert_eq!(psi.len(), 500);
    assert!(psi[499][1..].iter().all(|p| *p < 1.0 && *p > 0.2));
    assert!(out.join("fatigue_fes.csv").exists());
    fs::remove_dir_all(&out).unwrap();
}

#[test]
fn bad_input_exits_1_and_writes_nothing() {
    let out = scratch("bad");
    let o = run(&["coactuate", "--data", "/nonexistent/dir", "--out", s(&out)]);
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("gait_cycle.csv"), "{err}");
    assert!(!out.exists());
    let o = run(&[
        "coactuate",
        "--data",
        s(&data()),
        "--delta",
        "2",
        "--out",
        s(&out),
    ]);
    // Out of its range: a usage error naming the option and the range.
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr)
        .contains("invalid value '2' for '--delta <DELTA>': 2 is outside [0, 1]"));
    assert!(!out.exists());
    let o = run(&[
        "coactuate",
        "--data",
        s(&data()),
        "--orthosis-max",
        "80,80",
        "--out",
        s(&out),
    ]);
    assert_eq!(o.status.code(), Some(2));
    let o = run(&[
        "coactuate",
        "--data",
        s(&data()),
        "--cost",
        "cf9",
        "--out",
        s(&out),
    ]);
    assert_eq!(o.status.code(), Some(2));
}
