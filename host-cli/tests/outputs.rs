//! What every output kind gets (a character device, a FIFO, `-`, a symbolic link, a
//! regular file), outputs that name an input or each other, interrupted and killed
//! runs, and each command's failure behaviour: nothing at the requested paths.

use std::fs;
use std::io::Read;
use std::os::unix::fs::FileTypeExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

mod common;

use common::{fails, repo, run, run_ok, s, Scratch, BIN, PATTERN};

fn scratch(test: &str) -> Scratch {
    Scratch::new("outputs", test)
}

/// The trajectory `simulate` writes for 5 s of the example pattern, as a reference.
fn reference_csv(d: &Scratch) -> String {
    let p = d.input("reference.csv");
    common::simulate_to(&p, &["--quiet"]);
    fs::read_to_string(p).unwrap()
}

fn simulate(out: &Path, extra: &[&str]) -> common::Run {
    let pattern = repo(PATTERN);
    let mut args = common::simulate_args(&pattern, out, extra);
    args.push("--quiet");
    run(&args)
}

#[test]
fn dev_null_stays_a_character_device() {
    let r = simulate(Path::new("/dev/null"), &["--record", "/dev/null"]);
    assert_eq!(r.code, Some(0), "{r:#?}");
    let m = fs::metadata("/dev/null").unwrap();
    assert!(m.file_type().is_char_device(), "/dev/null was replaced");
}

#[test]
fn a_character_device_node_is_written_in_place() {
    let d = scratch("mknod");
    let dev = d.out("null");
    // A node of /dev/null's device (1, 3): writes vanish, the node must stay a node.
    let made = Command::new("mknod")
        .args([s(&dev), "c", "1", "3"])
        .status()
        .unwrap();
    assert!(made.success(), "mknod needs root");
    let r = simulate(&dev, &[]);
    assert_eq!(r.code, Some(0), "{r:#?}");
    assert!(fs::metadata(&dev).unwrap().file_type().is_char_device());
    assert_eq!(
        d.out_entries(),
        ["null"],
        "temporary left beside the device"
    );
}

#[test]
fn a_fifo_is_written_in_place_and_its_reader_gets_the_whole_output() {
    let d = scratch("fifo");
    let expected = reference_csv(&d);
    let fifo = d.out("pipe");
    assert!(Command::new("mkfifo")
        .arg(s(&fifo))
        .status()
        .unwrap()
        .success());
    let reader = {
        let fifo = fifo.clone();
        std::thread::spawn(move || {
            let mut text = String::new();
            fs::File::open(&fifo)
                .unwrap()
                .read_to_string(&mut text)
                .unwrap();
            text
        })
    };
    let r = simulate(&fifo, &[]);
    assert_eq!(r.code, Some(0), "{r:#?}");
    // Checked before waiting for the reader, which a replaced node would leave blocked.
    assert!(fs::metadata(&fifo).unwrap().file_type().is_fifo());
    assert_eq!(reader.join().unwrap(), expected);
    assert_eq!(d.out_entries(), ["pipe"]);
}

#[test]
fn dash_is_standard_output_alone() {
    let d = scratch("dash");
    let expected = reference_csv(&d);
    let pattern = repo(PATTERN);
    let r = run(&common::simulate_args(&pattern, Path::new("-"), &[]));
    assert_eq!(r.code, Some(0), "{r:#?}");
    // No summary mixed in: standard output is the CSV, byte for byte.
    assert_eq!(r.stdout, expected);
    assert!(r.stderr.is_empty(), "{}", r.stderr);
    assert!(!Path::new("-").exists());
    // --json prints on standard output too: refused before anything runs.
    fails(
        &common::simulate_args(&pattern, Path::new("-"), &["--json"]),
        &["--json and --out name the same output"],
    );
    // The decoded pattern to `-` (the device form's JSON).
    let bin = d.out("p.bin");
    run_ok(&["pattern", "encode", &pattern, "--out", s(&bin), "--quiet"]);
    let r = run_ok(&["pattern", "decode", s(&bin), "--out", "-"]);
    assert!(r.stdout.contains("\"channels\""), "{}", r.stdout);
}

#[test]
fn a_symbolic_link_is_followed_and_stays_a_link() {
    let d = scratch("link");
    let expected = reference_csv(&d);
    let (real, link) = (d.out("real.csv"), d.out("link.csv"));
    fs::write(&real, "old").unwrap();
    std::os::unix::fs::symlink("real.csv", &link).unwrap();
    let r = simulate(&link, &[]);
    assert_eq!(r.code, Some(0), "{r:#?}");
    assert!(fs::symlink_metadata(&link)
        .unwrap()
        .file_type()
        .is_symlink());
    assert_eq!(fs::read_to_string(&real).unwrap(), expected);
    // A dangling link: the file it names is created.
    let (target, dangling) = (d.out("new.csv"), d.out("dangling.csv"));
    std::os::unix::fs::symlink("new.csv", &dangling).unwrap();
    assert_eq!(simulate(&dangling, &[]).code, Some(0));
    assert_eq!(fs::read_to_string(&target).unwrap(), expected);
    assert_eq!(
        d.out_entries(),
        ["dangling.csv", "link.csv", "new.csv", "real.csv"]
    );
}

#[test]
fn a_regular_file_keeps_its_permissions_and_is_replaced_whole() {
    use std::os::unix::fs::PermissionsExt;
    let d = scratch("regular");
    let expected = reference_csv(&d);
    let out = d.out("t.csv");
    fs::write(&out, "old").unwrap();
    fs::set_permissions(&out, fs::Permissions::from_mode(0o640)).unwrap();
    assert_eq!(simulate(&out, &[]).code, Some(0));
    assert_eq!(fs::read_to_string(&out).unwrap(), expected);
    assert_eq!(
        fs::metadata(&out).unwrap().permissions().mode() & 0o777,
        0o640
    );
    assert_eq!(d.out_entries(), ["t.csv"]);
}

#[test]
fn an_output_naming_an_input_is_refused_before_anything_runs() {
    let d = scratch("input");
    let pattern = d.write_input("p.json", fs::read(repo(PATTERN)).unwrap());
    let before = fs::read(&pattern).unwrap();
    fails(
        &["pattern", "supervise", s(&pattern), "--out", s(&pattern)],
        &["--out names the input FILE"],
    );
    // Through a link, and for --record.
    let alias = d.out("alias.json");
    std::os::unix::fs::symlink(&pattern, &alias).unwrap();
    fails(
        &[
            "simulate",
            "--pattern",
            s(&pattern),
            "--duration",
            "5",
            "--out",
            s(&d.out("t.csv")),
            "--record",
            s(&alias),
        ],
        &["--record names the input --pattern"],
    );
    fails(
        &["pattern", "encode", s(&pattern), "--out", s(&pattern)],
        &["--out names the input FILE"],
    );
    fails(
        &["plot", s(&pattern), "--out", s(&pattern)],
        &["--out names the input INPUT"],
    );
    assert_eq!(fs::read(&pattern).unwrap(), before, "the input was touched");
    assert_eq!(d.out_entries(), ["alias.json"]);
}

#[test]
fn two_outputs_naming_one_path_are_refused_before_anything_runs() {
    let d = scratch("twice");
    let pattern = repo(PATTERN);
    let x = d.out("x.csv");
    fails(
        &[
            "pattern",
            "supervise",
            &pattern,
            "--out",
            s(&x),
            "--events",
            s(&x),
        ],
        &["--events and --out name the same output"],
    );
    fails(
        &common::simulate_args(&pattern, &x, &["--record", s(&x)]),
        &["--record and --out name the same output"],
    );
    // Two spellings of one path.
    let other = d.out("../out/x.csv");
    fails(
        &common::simulate_args(&pattern, &x, &["--record", s(&other)]),
        &["name the same output"],
    );
    assert!(d.out_entries().is_empty(), "{:?}", d.out_entries());
}

/// The example pattern made to last `seconds`.
fn long_pattern(d: &Scratch, seconds: u32) -> PathBuf {
    let text = fs::read_to_string(repo(PATTERN)).unwrap().replace(
        "\"duration_s\": 5.0",
        &format!("\"duration_s\": {seconds}.0"),
    );
    assert!(text.contains(&format!("{seconds}.0")));
    d.write_input("long.json", text)
}

/// Starts a long simulation (120 s at 1 ms: some 35 MB of CSV) of `pattern` into `out`.
fn start_long_simulation(pattern: &Path, out: &Path) -> std::process::Child {
    Command::new(BIN)
        .args([
            "simulate",
            "--pattern",
            s(pattern),
            "--duration",
            "120",
            "--out",
            s(out),
            "--quiet",
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// Waits until a temporary of `out` holds data; returns its path.
fn wait_for_temporary(out: &Path, child: &mut std::process::Child) -> PathBuf {
    let dir = out.parent().unwrap();
    let prefix = format!(".{}.tmp-", out.file_name().unwrap().to_string_lossy());
    let start = Instant::now();
    loop {
        for e in fs::read_dir(dir).unwrap().flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            if name.starts_with(&prefix) && e.metadata().is_ok_and(|m| m.len() > 0) {
                return e.path();
            }
        }
        if let Some(status) = child.try_wait().unwrap() {
            let mut err = String::new();
            child
                .stderr
                .take()
                .unwrap()
                .read_to_string(&mut err)
                .unwrap();
            panic!("the run ended ({status}) before its temporary was seen: {err}");
        }
        assert!(start.elapsed() < Duration::from_secs(120), "no temporary");
        std::thread::sleep(Duration::from_millis(1));
    }
}

#[test]
fn a_killed_run_leaves_no_partial_file_and_the_next_run_removes_its_temporary() {
    let d = scratch("sigkill");
    let out = d.out("t.csv");
    let mut child = start_long_simulation(&long_pattern(&d, 120), &out);
    let tmp = wait_for_temporary(&out, &mut child);
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    assert!(!out.exists(), "a partial file at the target");
    assert!(tmp.exists(), "the kill came too late to test anything");
    // The next run to the same path recognises the dead process's temporary.
    assert_eq!(simulate(&out, &[]).code, Some(0));
    assert!(!tmp.exists(), "the stale temporary was kept");
    assert_eq!(d.out_entries(), ["t.csv"]);
}

#[test]
fn sigterm_and_sigint_remove_the_temporaries() {
    for (signal, code) in [("TERM", 143), ("INT", 130)] {
        let d = scratch(&format!("sig{signal}"));
        let out = d.out("t.csv");
        fs::write(&out, "old").unwrap();
        let mut child = start_long_simulation(&long_pattern(&d, 120), &out);
        wait_for_temporary(&out, &mut child);
        let sent = Command::new("kill")
            .args([&format!("-{signal}"), &child.id().to_string()])
            .status()
            .unwrap();
        assert!(sent.success());
        let status = child.wait().unwrap();
        assert_eq!(status.code(), Some(code), "SIG{signal}");
        assert_eq!(fs::read_to_string(&out).unwrap(), "old", "SIG{signal}");
        assert_eq!(d.out_entries(), ["t.csv"], "SIG{signal}: temporaries left");
    }
}

#[test]
fn one_unwritable_output_leaves_none_of_the_others() {
    let d = scratch("partial");
    let pattern = repo(PATTERN);
    let missing = d.out("no/such/dir/x.csv");
    let out = d.out("pulses.csv");
    fails(
        &[
            "pattern",
            "supervise",
            &pattern,
            "--out",
            s(&out),
            "--events",
            s(&missing),
        ],
        &["cannot write", "no/such/dir/x.csv"],
    );
    fails(
        &common::simulate_args(&pattern, &out, &["--record", s(&missing)]),
        &["no/such/dir/x.csv"],
    );
    // identify: the model is not written when the report cannot be.
    let proto = d.out("proto");
    run_ok(&[
        "identify",
        "simulate-protocol",
        "--out",
        s(&proto),
        "--quiet",
    ]);
    let model = d.out("model.toml");
    fails(
        &[
            "identify",
            "geometry",
            "--data",
            s(&proto),
            "--out",
            s(&model),
            "--report",
            s(&missing),
        ],
        &["no/such/dir/x.csv"],
    );
    assert_eq!(d.out_entries(), ["proto"]);
}

#[test]
fn simulate_protocol_writes_its_folder_whole_and_keeps_foreign_files() {
    let d = scratch("protocol");
    let proto = d.out("proto");
    run_ok(&[
        "identify",
        "simulate-protocol",
        "--out",
        s(&proto),
        "--quiet",
    ]);
    let first: Vec<String> = ls(&proto);
    assert!(first.contains(&"dynamic.csv".to_string()), "{first:?}");
    // A second run replaces it whole.
    run_ok(&[
        "identify",
        "simulate-protocol",
        "--out",
        s(&proto),
        "--seed",
        "2",
        "--noise",
        "realistic",
        "--quiet",
    ]);
    assert_eq!(ls(&proto), first);
    assert_eq!(d.out_entries(), ["proto"], "temporaries left");
    // A folder holding anything else is the user's: refused, untouched.
    fs::write(proto.join("notes.txt"), "mine").unwrap();
    fails(
        &["identify", "simulate-protocol", "--out", s(&proto)],
        &["notes.txt", "does not write"],
    );
    assert_eq!(fs::read_to_string(proto.join("notes.txt")).unwrap(), "mine");
}

fn ls(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

fn data() -> String {
    repo("data/gait2392_walk")
}

#[test]
fn coactuate_fail_on_infeasible_writes_nothing_and_without_it_everything() {
    let d = scratch("coact");
    let (out, rec) = (d.out("co"), d.out("co.mcap"));
    let data = data();
    let args = [
        "coactuate",
        "--data",
        &data,
        "--force-model",
        "strict",
        "--out",
        s(&out),
        "--record",
        s(&rec),
        "--quiet",
    ];
    let mut strict = args.to_vec();
    strict.push("--fail-on-infeasible");
    let refused = |args: &[&str]| {
        let r = run(args);
        assert_eq!(r.code, Some(1), "{r:#?}");
        assert!(
            r.stderr.contains(
                "Error: 40 frame(s) have no solution (--fail-on-infeasible); nothing was written"
            ),
            "{}",
            r.stderr
        );
    };
    refused(&strict);
    assert!(d.out_entries().is_empty(), "{:?}", d.out_entries());
    // Without the flag the same run writes everything and exits 0.
    let r = run(&args);
    assert_eq!(r.code, Some(0), "{r:#?}");
    assert!(
        r.stderr.contains("frame(s) have no solution"),
        "{}",
        r.stderr
    );
    assert_eq!(d.out_entries(), ["co", "co.mcap"]);
    assert!(ls(&out).contains(&"summary.json".to_string()));
    // A failing run over an earlier one leaves the earlier one as it was.
    let before = fs::read(out.join("summary.json")).unwrap();
    refused(&strict);
    assert_eq!(fs::read(out.join("summary.json")).unwrap(), before);
    assert_eq!(d.out_entries(), ["co", "co.mcap"]);
    // Bad input: nothing either.
    let bad = d.out("bad");
    fails(
        &[
            "coactuate",
            "--data",
            s(&d.input("nothing")),
            "--out",
            s(&bad),
        ],
        &["dataset"],
    );
    assert!(!bad.exists());
    assert_eq!(d.out_entries(), ["co", "co.mcap"]);
}

#[test]
fn synthesize_unconverged_writes_only_the_failure_report() {
    let d = scratch("synth");
    let (out, report, traj, rec, failed) = (
        d.out("p.json"),
        d.out("r.json"),
        d.out("t.csv"),
        d.out("s.mcap"),
        d.out("failed.json"),
    );
    let args = |iterations: &'static str| {
        vec![
            "synthesize".to_string(),
            "--strategy".into(),
            "quad-tracking".into(),
            "--samples".into(),
            "6".into(),
            "--max-iterations".into(),
            iterations.into(),
            "--out".into(),
            s(&out).into(),
            "--report".into(),
            s(&report).into(),
            "--trajectory".into(),
            s(&traj).into(),
            "--record".into(),
            s(&rec).into(),
            "--report-on-failure".into(),
            s(&failed).into(),
        ]
    };
    let a = args("1");
    let a: Vec<&str> = a.iter().map(String::as_str).collect();
    fails(&a, &["ended with status", "nothing written but the report"]);
    assert_eq!(d.out_entries(), ["failed.json"]);
    let v: serde_json::Value = serde_json::from_str(&fs::read_to_string(&failed).unwrap()).unwrap();
    assert_ne!(v["status"], "converged");
    assert!(
        v["history"].as_array().is_some_and(|h| !h.is_empty()),
        "{v}"
    );
    // Converged: every requested output, and nothing at --report-on-failure.
    fs::remove_file(&failed).unwrap();
    let a = args("60");
    let a: Vec<&str> = a.iter().map(String::as_str).collect();
    let r = run(&a);
    assert_eq!(r.code, Some(0), "{r:#?}");
    assert_eq!(d.out_entries(), ["p.json", "r.json", "s.mcap", "t.csv"]);
}

#[test]
fn bad_input_leaves_nothing_in_every_command() {
    let d = scratch("bad");
    let bad = d.write_input("bad.json", "{ not json");
    let csv = d.write_input("bad.csv", "t_s,activation\n0,x\n");
    let o = |n: &str| s(&d.out(n)).to_string();
    let b = s(&bad).to_string();
    let c = s(&csv).to_string();
    let cases: Vec<Vec<String>> = vec![
        vec![
            "simulate",
            "--pattern",
            &b,
            "--duration",
            "1",
            "--out",
            &o("t.csv"),
        ],
        vec![
            "pattern",
            "supervise",
            &b,
            "--out",
            &o("p.csv"),
            "--events",
            &o("e.csv"),
        ],
        vec!["pattern", "encode", &b, "--out", &o("p.bin")],
        vec!["pattern", "decode", &b, "--out", &o("p.json")],
        vec!["limits", "show", "--limits", &b, "--out", &o("l.toml")],
        vec![
            "invert",
            "--input",
            &c,
            "--frequency-hz",
            "30",
            "--out",
            &o("i.csv"),
        ],
        vec![
            "muscle",
            "ding",
            "--pulses",
            &c,
            "--duration-s",
            "1",
            "--out",
            &o("d.csv"),
        ],
        vec![
            "muscle",
            "simulate",
            "--input",
            &c,
            "--max-isometric-force-n",
            "1000",
            "--optimal-fiber-length-m",
            "0.1",
            "--tendon-slack-length-m",
            "0.2",
            "--out",
            &o("m.csv"),
        ],
        vec![
            "identify",
            "all",
            "--data",
            &b,
            "--out",
            &o("m.toml"),
            "--report",
            &o("r.json"),
        ],
        vec![
            "identify",
            "simulate-protocol",
            "--model",
            &b,
            "--out",
            &o("proto"),
        ],
        vec!["record", "convert-firmware", &b, "--out", &o("f.mcap")],
        vec!["plot", &b, "--out", &o("x.png")],
        vec![
            "synthesize",
            "--strategy",
            "tracking",
            "--model",
            &b,
            "--out",
            &o("s.json"),
            "--report-on-failure",
            &o("f.json"),
        ],
        vec![
            "coactuate",
            "--data",
            &b,
            "--out",
            &o("co"),
            "--record",
            &o("co.mcap"),
        ],
    ]
    .into_iter()
    .map(|v| v.into_iter().map(String::from).collect())
    .collect();
    for case in &cases {
        let args: Vec<&str> = case.iter().map(String::as_str).collect();
        let r = run(&args);
        assert_eq!(r.code, Some(1), "{args:?}: {r:#?}");
        assert!(r.stderr.starts_with("Error: "), "{args:?}: {}", r.stderr);
        assert!(
            d.out_entries().is_empty(),
            "{args:?} left {:?}",
            d.out_entries()
        );
    }
}
