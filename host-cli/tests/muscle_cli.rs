//! The `myostim muscle …` and `myostim invert` subcommands, run as the built binary:
//! results against the OpenSim reference, exit codes, error messages naming line and
//! column, and no output file on failure.

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const BIN: &str = env!("CARGO_BIN_EXE_myostim");

fn golden(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../tests/golden/opensim")
        .join(name)
}

fn scratch(test: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("myostim-muscle-cli-{}-{test}", std::process::id()));
    let _ = fs::remove_dir_all(&d);
    fs::create_dir_all(&d).unwrap();
    d
}

fn run(args: &[&str]) -> Output {
    Command::new(BIN).args(args).output().unwrap()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Numeric CSV (header, rows) without comment lines.
fn read_csv(p: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = fs::read_to_string(p).unwrap();
    let mut lines = text.lines().filter(|l| !l.starts_with('#'));
    let header = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    (header, rows)
}

#[test]
fn muscle_simulate_matches_the_opensim_reference() {
    let d = scratch("sim");
    let (_, rows) = read_csv(&golden("compliant_imposed_activation.csv"));
    let mut input =
        String::from("# imposed activation\nt_s,activation,mtu_length_m,mtu_velocity_m_s\n");
    for r in &rows {
        input.push_str(&format!("{:?},{:?},{:?},{:?}\n", r[0], r[1], r[2], r[3]));
    }
    let inp = d.join("in.csv");
    fs::write(&inp, input).unwrap();
    let out = d.join("out.csv");
    let o = run(&[
        "muscle",
        "simulate",
        "--input",
        s(&inp),
        "--out",
        s(&out),
        "--max-isometric-force-n",
        "1200",
        "--optimal-fiber-length-m",
        "0.08",
        "--tendon-slack-length-m",
        "0.3",
        "--pennation-angle-rad",
        "0.2",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (header, got) = read_csv(&out);
    let col = |n: &str| header.iter().position(|h| h == n).unwrap();
    assert_eq!(got.len(), rows.len());
    // The CLI starts from its own equilibrium (not OpenSim's fibre length): the
    // tendon force still agrees within 1e-3 relative (floor 1e-3·F0).
    let worst = got
        .iter()
        .zip(&rows)
        .map(|(g, r)| (g[col("tendon_force_N")] - r[8]).abs() / r[8].abs().max(1.2))
        .fold(0.0, f64::max);
    assert!(worst < 1e-3, "{worst}");
}

#[test]
fn malformed_csv_names_line_and_column_and_writes_nothing() {
    let d = scratch("bad");
    let inp = d.join("bad.csv");
    fs::write(
        &inp,
        "t_s,activation,mtu_length_m\n0,0.1,0.4\n0.002,0.1x,0.4\n",
    )
    .unwrap();
    let out = d.join("out.csv");
    let o = run(&[
        "muscle",
        "simulate",
        "--input",
        s(&inp),
        "--out",
        s(&out),
        "--max-isometric-force-n",
        "1000",
        "--optimal-fiber-length-m",
        "0.1",
        "--tendon-slack-length-m",
        "0.2",
    ]);
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("line 3, column 2 (activation): '0.1x' is not a number"),
        "{err}"
    );
    assert!(!out.exists());
    // A missing column and an activation above 1.
    fs::write(&inp, "t_s,activation\n0,0.1\n").unwrap();
    let o = run(&[
        "muscle",
        "simulate",
        "--input",
        s(&inp),
        "--out",
        s(&out),
        "--max-isometric-force-n",
        "1000",
        "--optimal-fiber-length-m",
        "0.1",
        "--tendon-slack-length-m",
        "0.2",
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("missing column 'mtu_length_m'"));
    fs::write(
        &inp,
        "t_s,activation,mtu_length_m\n0,0.1,0.3\n0.01,1.5,0.3\n",
    )
    .unwrap();
    let o = run(&[
        "muscle",
        "simulate",
        "--input",
        s(&inp),
        "--out",
        s(&out),
        "--max-isometric-force-n",
        "1000",
        "--optimal-fiber-length-m",
        "0.1",
        "--tendon-slack-length-m",
        "0.2",
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr)
        .contains("data row 2: activation = 1.5 is outside [0, 1]"));
    // An unknown parameter override.
    fs::write(
        &inp,
        "t_s,activation,mtu_length_m\n0,0.1,0.3\n0.01,0.5,0.3\n",
    )
    .unwrap();
    let o = run(&[
        "muscle",
        "simulate",
        "--input",
        s(&inp),
        "--out",
        s(&out),
        "--max-isometric-force-n",
        "1000",
        "--optimal-fiber-length-m",
        "0.1",
        "--tendon-slack-length-m",
        "0.2",
        "--set",
        "flenn=1.5",
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("unknown Thelen 2003 parameter 'flenn'"));
    assert!(!out.exists());
}

#[test]
fn invert_reports_unreachable_samples() {
    let d = scratch("inv");
    let inp = d.join("act.csv");
    // 0.3 for 0.5 s (reachable: 32 mA at 30 Hz, where Sf = 1), then 1.2 (above what
    // 60 mA gives).
    let mut text = String::from("t_s,activation\n");
    for i in 0..1000 {
        text.push_str(&format!(
            "{},{}\n",
            i as f64 * 1e-3,
            if i < 500 { 0.3 } else { 1.2 }
        ));
    }
    fs::write(&inp, text).unwrap();
    let out = d.join("stim.csv");
    let o = run(&[
        "invert",
        "--input",
        s(&inp),
        "--out",
        s(&out),
        "--frequency-hz",
        "30",
        "--json",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v = String::from_utf8_lossy(&o.stdout);
    assert!(
        v.contains("\"above_saturation\":500") && v.contains("\"first_unreachable_t_s\":0.499"),
        "{v}"
    );
    let (header, rows) = read_csv(&out);
    assert_eq!(
        header,
        [
            "t_s",
            "activation",
            "excitation",
            "amplitude_mA",
            "reach",
            "limited"
        ]
    );
    assert!((rows[100][3] - 32.0).abs() < 1e-9 && rows[100][4] == 0.0);
    assert!(rows[800][3] == 60.0 && rows[800][4] == 1.0);
    // 60 mA is below the 130 mA ceiling: nothing held to it.
    assert!(rows.iter().all(|r| r[5] == 0.0));
    // Non-uniform sampling is refused and nothing is written.
    fs::write(&inp, "t_s,activation\n0,0.1\n0.001,0.1\n0.003,0.1\n").unwrap();
    let out2 = d.join("stim2.csv");
    let o = run(&[
        "invert",
        "--input",
        s(&inp),
        "--out",
        s(&out2),
        "--intensity",
        "50",
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("not uniformly sampled: sample 2"));
    assert!(!out2.exists());
    // Neither --frequency-hz nor --intensity: a usage error.
    let o = run(&["invert", "--input", s(&inp), "--out", s(&out2)]);
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn muscle_ding_force_builds_up_over_a_train() {
    let d = scratch("ding");
    let inp = d.join("pulses.csv");
    let mut text = String::from("t_s,pulse_width_us\n");
    for k in 0..20 {
        text.push_str(&format!("{},300\n", k as f64 * 0.03));
    }
    fs::write(&inp, text).unwrap();
    let out = d.join("force.csv");
    let o = run(&[
        "muscle",
        "ding",
        "--pulses",
        s(&inp),
        "--out",
        s(&out),
        "--model",
        "ding2007",
        "--duration-s",
        "1.0",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (header, rows) = read_csv(&out);
    assert_eq!(header[..2], ["t_s", "force_N"]);
    assert_eq!(rows.len(), 1001);
    // Force before the 2nd pulse < before the 10th; relaxed well after the train.
    assert!(rows[29][1] < rows[269][1] && rows[1000][1] < 0.05 * rows[269][1]);
    // ding2007 without the pulse-width column.
    fs::write(&inp, "t_s\n0\n").unwrap();
    let o = run(&[
        "muscle",
        "ding",
        "--pulses",
        s(&inp),
        "--out",
        s(&out),
        "--model",
        "ding2007",
        "--duration-s",
        "1.0",
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("missing column 'pulse_width_us'"));
}
