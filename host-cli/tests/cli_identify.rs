//! `myostim identify …` run as the built binary: a simulated protocol identified end to
//! end, and the errors (exit code 1, the problem named, no output written).

use std::fs;
use std::path::PathBuf;
use std::process::{Command, Output};

const BIN: &str = env!("CARGO_BIN_EXE_myostim");

fn scratch(test: &str) -> PathBuf {
    let root =
        std::env::temp_dir().join(format!("myostim-cli-ident-{}-{test}", std::process::id()));
    let _ = fs::remove_dir_all(&root);
    fs::create_dir_all(&root).unwrap();
    root
}

fn run(args: &[&str]) -> Output {
    Command::new(BIN).args(args).output().unwrap()
}

fn s(p: &std::path::Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn a_simulated_protocol_is_identified_end_to_end() {
    let dir = scratch("e2e");
    // The subject: the default model with Fcm 280 N and b 0.5.
    let subject = dir.join("subject.toml");
    let text = myostim_host::model::to_toml(&Default::default())
        .replacen(
            "max_isometric_force_N = 330.0",
            "max_isometric_force_N = 280.0",
            1,
        )
        .replacen(
            "force_length_shape_b = 0.45",
            "force_length_shape_b = 0.5",
            1,
        );
    fs::write(&subject, text).unwrap();
    let proto = dir.join("proto");
    let o = run(&[
        "identify",
        "simulate-protocol",
        "--model",
        s(&subject),
        "--out",
        s(&proto),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for f in [
        "geometry.csv",
        "passive_static.csv",
        "pendulum.csv",
        "force_length.csv",
        "recruitment.csv",
        "dynamic.csv",
        "dynamic_repeat.csv",
    ] {
        assert!(proto.join(f).exists(), "{f} missing");
    }
    let (model, report) = (dir.join("model.toml"), dir.join("report.json"));
    let o = run(&[
        "identify",
        "all",
        "--data",
        s(&proto),
        "--out",
        s(&model),
        "--report",
        s(&report),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let id = myostim_host::model::load_file(&model).unwrap();
    assert!(
        (id.quadriceps.f_cm - 280.0).abs() < 0.01 * 280.0,
        "{}",
        id.quadriceps.f_cm
    );
    assert!(
        (id.quadriceps.b - 0.5).abs() < 0.01 * 0.5,
        "{}",
        id.quadriceps.b
    );
    let r: serde_json::Value = serde_json::from_str(&fs::read_to_string(&report).unwrap()).unwrap();
    let steps = r["steps"].as_array().unwrap();
    assert_eq!(steps.len(), 8, "geometry, passive, then (c)–(e) twice");
    for st in steps {
        assert!(st["nrmsd_percent"].as_f64().unwrap() < 0.05, "{st}");
    }
    // The later session: Fcm 0.75 × 280 N.
    let updated = dir.join("updated.toml");
    let o = run(&[
        "identify",
        "fcm-update",
        "--data",
        s(&proto),
        "--model",
        s(&model),
        "--out",
        s(&updated),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let up = myostim_host::model::load_file(&updated).unwrap();
    assert!(
        (up.quadriceps.f_cm - 210.0).abs() < 0.01 * 210.0,
        "{}",
        up.quadriceps.f_cm
    );
    assert!(String::from_utf8_lossy(&o.stdout).contains("before the update"));
    fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bad_data_exit_1_naming_the_problem_and_write_nothing() {
    let dir = scratch("errors");
    let proto = dir.join("proto");
    let o = run(&[
        "identify",
        "simulate-protocol",
        "--noise",
        "realistic",
        "--out",
        s(&proto),
    ]);
    assert!(o.status.success());
    let out = dir.join("model.toml");

    // A malformed number: file, line and column named.
    let path = proto.join("dynamic.csv");
    let text = fs::read_to_string(&path).unwrap();
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    lines[4] = lines[4].replacen(",20,", ",2O,", 1);
    fs::write(&path, lines.join("\n")).unwrap();
    let o = run(&[
        "identify",
        "mechanical",
        "--data",
        s(&proto),
        "--out",
        s(&out),
    ]);
    assert_eq!(o.status.code(), Some(1));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains("dynamic.csv") && e.contains("line 5, column 4 ('frequency_Hz'): '2O'"),
        "{e}"
    );
    assert!(!out.exists());

    // No stimulation: the parameters are named as undeterminable.
    let flat: Vec<String> = text
        .lines()
        .enumerate()
        .map(|(i, l)| {
            if i == 0 {
                l.to_string()
            } else {
                let mut f: Vec<&str> = l.split(',').collect();
                f[2] = "0";
                f.join(",")
            }
        })
        .collect();
    fs::write(&path, flat.join("\n")).unwrap();
    let o = run(&[
        "identify",
        "mechanical",
        "--data",
        s(&proto),
        "--out",
        s(&out),
    ]);
    assert_eq!(o.status.code(), Some(1));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains("quadriceps.max_isometric_force_N") && e.contains("no stimulation"),
        "{e}"
    );
    assert!(!out.exists());

    // A missing trial and a missing folder.
    fs::remove_file(proto.join("dynamic_repeat.csv")).unwrap();
    let o = run(&[
        "identify",
        "fcm-update",
        "--data",
        s(&proto),
        "--out",
        s(&out),
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("dynamic_repeat.csv"));
    let o = run(&[
        "identify",
        "all",
        "--data",
        s(&dir.join("nowhere")),
        "--out",
        s(&out),
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("not a directory"));
    assert!(!out.exists());

    // A bad noise level is refused before anything is written.
    let o = run(&[
        "identify",
        "simulate-protocol",
        "--angle-noise-deg=-1",
        "--out",
        s(&dir.join("p2")),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr)
        .contains("'--angle-noise-deg <ANGLE_NOISE_DEG>': -1 is outside [0, 10]"));
    assert!(!dir.join("p2").exists());
    fs::remove_dir_all(&dir).unwrap();
}
