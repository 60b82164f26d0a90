//! `myostim device …` against the simulated device (the firmware's link code on a
//! pseudo-terminal): every golden pattern's delivered pulses and events are byte for
//! byte those of `myostim pattern supervise` of the same bytes; refusals are reported
//! with their reason; bad command lines fail cleanly.

mod common;

use common::{fails, repo, run, run_ok, s, Scratch};
use myostim_core::safety::Limits;
use myostim_host::link::SimDevice;

const GOLDEN: [&str; 4] = [
    "quadriceps_ramp_20hz",
    "variable_frequency_pauses",
    "two_channels_doublets_ramps",
    "clamped_triplets",
];

#[test]
fn golden_patterns_over_the_link_are_byte_identical_to_supervise() {
    let sc = Scratch::new("device", "golden");
    // One device for every run: each `device run` is a new connection to it.
    let dev = SimDevice::start(Limits::default()).unwrap();
    for name in GOLDEN {
        let json = repo(&format!("tests/golden/supervise/{name}.json"));
        let limits = repo(&format!("tests/golden/supervise/{name}.limits.toml"));
        let bin = sc.input(&format!("{name}.bin"));
        let mut enc = vec!["pattern", "encode", &json, "--out", s(&bin)];
        if std::path::Path::new(&limits).exists() {
            enc.extend(["--limits", &limits]);
        }
        run_ok(&enc);
        let (hp, he) = (
            sc.out(&format!("{name}.host.csv")),
            sc.out(&format!("{name}.host.events.csv")),
        );
        run_ok(&[
            "pattern",
            "supervise",
            s(&bin),
            "--out",
            s(&hp),
            "--events",
            s(&he),
        ]);
        let (dp, de, rec) = (
            sc.out(&format!("{name}.dev.csv")),
            sc.out(&format!("{name}.dev.events.csv")),
            sc.out(&format!("{name}.mcap")),
        );
        let r = run_ok(&[
            "device",
            "run",
            s(&bin),
            "--port",
            dev.port(),
            "--out",
            s(&dp),
            "--events",
            s(&de),
            "--record",
            s(&rec),
        ]);
        assert!(r.stdout.contains("Finished"), "{}", r.stdout);
        let host = std::fs::read(&hp).unwrap();
        assert!(host.len() > 100);
        assert_eq!(
            String::from_utf8(std::fs::read(&dp).unwrap()).unwrap(),
            String::from_utf8(host).unwrap(),
            "{name}: pulses"
        );
        assert_eq!(
            String::from_utf8(std::fs::read(&de).unwrap()).unwrap(),
            String::from_utf8(std::fs::read(&he).unwrap()).unwrap(),
            "{name}: events"
        );
        assert!(std::fs::metadata(&rec).unwrap().len() > 0);
    }
}

#[test]
fn refusals_name_their_reason_and_write_nothing() {
    let sc = Scratch::new("device", "refusals");
    let dev = SimDevice::start(Limits::default()).unwrap();
    let bin = sc.input("p.bin");
    run_ok(&[
        "pattern",
        "encode",
        &repo("tests/golden/supervise/quadriceps_ramp_20hz.json"),
        "--out",
        s(&bin),
    ]);
    let mut bytes = std::fs::read(&bin).unwrap();
    let mid = bytes.len() / 2;
    bytes[mid] ^= 0x10;
    let bad = sc.write_input("bad.bin", &bytes);
    // The host refuses it itself (the same decoder) before anything is sent.
    fails(
        &["device", "upload", s(&bad), "--port", dev.port()],
        &["bad.bin", "bad CRC"],
    );
    run_ok(&["device", "upload", s(&bin), "--port", dev.port()]);
    let out = sc.out("p.csv");
    fails(
        &[
            "device",
            "run",
            s(&bin),
            "--port",
            "/dev/does-not-exist",
            "--out",
            s(&out),
        ],
        &["/dev/does-not-exist", "cannot open"],
    );
    fails(&["device", "info"], &["--port PORT or --sim"]);
    // A heartbeat period outside its range is a usage error naming the option.
    let r = run(&[
        "device",
        "run",
        s(&bin),
        "--sim",
        "--out",
        s(&out),
        "--heartbeat-ms",
        "0",
    ]);
    assert_eq!(r.code, Some(2), "{}", r.stderr);
    assert!(
        r.stderr.contains("--heartbeat-ms") && r.stderr.contains("10..=5000"),
        "{}",
        r.stderr
    );
    assert!(sc.out_entries().is_empty());
    let r = run_ok(&["device", "estop", "--port", dev.port()]);
    assert!(
        r.stdout.contains("emergency stop acknowledged"),
        "{}",
        r.stdout
    );
    let r = run_ok(&["device", "info", "--port", dev.port()]);
    assert!(r.stdout.contains("state EmergencyStopped"), "{}", r.stdout);
}

/// Ctrl-C (SIGINT) or SIGTERM while a pattern plays sends the emergency stop, waits for
/// its acknowledgement and writes nothing (`device run`'s promise in `--help`).
#[test]
fn an_interrupted_run_sends_the_emergency_stop_and_writes_nothing() {
    for signal in ["-INT", "-TERM"] {
        let sc = Scratch::new("device", &format!("signal{signal}"));
        let out = sc.out("p.csv");
        let child = std::process::Command::new(common::BIN)
            .args([
                "device",
                "run",
                &repo("tests/golden/supervise/quadriceps_ramp_20hz.json"),
                "--sim",
                "--out",
                s(&out),
            ])
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        // The 5 s pattern plays in real time: well under way after 1.5 s.
        std::thread::sleep(std::time::Duration::from_millis(1500));
        let sent = std::process::Command::new("kill")
            .args([signal, &child.id().to_string()])
            .status()
            .unwrap();
        assert!(sent.success());
        let r = child.wait_with_output().unwrap();
        let stderr = String::from_utf8_lossy(&r.stderr);
        assert_ne!(r.status.code(), Some(0), "{signal}: {stderr}");
        assert!(
            stderr.contains("emergency stop sent") && stderr.contains("acknowledged"),
            "{signal}: {stderr}"
        );
        assert!(
            sc.out_entries().is_empty(),
            "{signal}: {:?}",
            sc.out_entries()
        );
    }
}
