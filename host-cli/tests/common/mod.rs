//! Helpers shared by the CLI test files: a scratch directory per test and a run of the
//! built binary. (Each test file uses a part of them.)
#![allow(dead_code)]

use std::fs;
use std::path::{Path, PathBuf};
use std::process::Command;

/// The built binary.
pub const BIN: &str = env!("CARGO_BIN_EXE_myostim");

/// The repository's root.
pub const ROOT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/..");

/// A path of the repository (`examples/…`, `tests/golden/…`) as an argument.
pub fn repo(p: &str) -> String {
    format!("{ROOT}/{p}")
}

/// A scratch directory per test, `in/` for inputs and `out/` for outputs, removed when
/// dropped.
pub struct Scratch {
    root: PathBuf,
}

impl Scratch {
    /// `kind` names the test file, `test` the test (together unique per process).
    pub fn new(kind: &str, test: &str) -> Self {
        let root =
            std::env::temp_dir().join(format!("myostim-{kind}-test-{}-{test}", std::process::id()));
        let _ = fs::remove_dir_all(&root);
        fs::create_dir_all(root.join("in")).unwrap();
        fs::create_dir_all(root.join("out")).unwrap();
        Scratch { root }
    }

    /// A path in the input directory.
    pub fn input(&self, name: &str) -> PathBuf {
        self.root.join("in").join(name)
    }

    /// Writes an input file and returns its path.
    pub fn write_input(&self, name: &str, bytes: impl AsRef<[u8]>) -> PathBuf {
        let p = self.input(name);
        fs::write(&p, bytes).unwrap();
        p
    }

    /// A path in the output directory.
    pub fn out(&self, name: &str) -> PathBuf {
        self.root.join("out").join(name)
    }

    /// The names of everything in the output directory (hidden files included), sorted.
    pub fn out_entries(&self) -> Vec<String> {
        let mut names: Vec<String> = fs::read_dir(self.root.join("out"))
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        names
    }

    /// Empties the output directory.
    pub fn clear_out(&self) {
        for n in self.out_entries() {
            fs::remove_file(self.out(&n)).unwrap();
        }
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = fs::remove_dir_all(&self.root);
    }
}

/// What a run of the binary gave.
#[derive(Debug)]
pub struct Run {
    pub code: Option<i32>,
    pub stdout: String,
    pub stderr: String,
}

/// Runs the binary with `args`.
pub fn run(args: &[&str]) -> Run {
    let out = Command::new(BIN)
        .args(args)
        .output()
        .expect("cannot start the myostim binary");
    Run {
        code: out.status.code(),
        stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
    }
}

/// A temporary path as a command-line argument.
pub fn s(p: &Path) -> &str {
    p.to_str().expect("temporary paths are UTF-8")
}

/// Runs and asserts success with nothing on stderr; returns the run.
pub fn run_ok(args: &[&str]) -> Run {
    let r = run(args);
    assert_eq!(r.code, Some(0), "myostim {args:?} failed: {r:#?}");
    assert!(
        r.stderr.is_empty(),
        "myostim {args:?} wrote to stderr: {r:#?}"
    );
    r
}

/// Runs, and asserts exit code 1 with an `Error:` message holding every needle, and no
/// panic; returns the run.
pub fn fails(args: &[&str], needles: &[&str]) -> Run {
    let r = run(args);
    assert_eq!(r.code, Some(1), "{args:?}: {} {}", r.stdout, r.stderr);
    assert!(r.stderr.starts_with("Error: "), "{}", r.stderr);
    assert!(!r.stderr.contains("panicked"), "{}", r.stderr);
    for n in needles {
        assert!(r.stderr.contains(n), "{args:?}: {n:?} not in {}", r.stderr);
    }
    r
}

/// Parses JSON text (a `--json` summary).
pub fn json(text: &str) -> serde_json::Value {
    serde_json::from_str(text).unwrap()
}

/// The demo's pattern (20 Hz quadriceps ramp), as a repository path.
pub const PATTERN: &str = "examples/patterns/quadriceps_ramp_20hz.json";

/// The arguments of `myostim simulate` of `pattern` (a path) for 5 s into `out`, then
/// `extra`.
pub fn simulate_args<'a>(pattern: &'a str, out: &'a Path, extra: &[&'a str]) -> Vec<&'a str> {
    let mut args = vec![
        "simulate",
        "--pattern",
        pattern,
        "--duration",
        "5",
        "--out",
        s(out),
    ];
    args.extend_from_slice(extra);
    args
}

/// `myostim simulate` of [`PATTERN`] for 5 s into `out` with the `extra` arguments.
pub fn simulate_to(out: &Path, extra: &[&str]) -> Run {
    let pattern = repo(PATTERN);
    run_ok(&simulate_args(&pattern, out, extra))
}

/// The golden supervision case `tests/golden/supervise/clamped_triplets` (pattern and
/// limits), as the path of its directory.
pub const SUPERVISE_GOLDEN: &str = "tests/golden/supervise";

/// `myostim pattern supervise` of the golden `clamped_triplets` pattern within its
/// limits, pulses into `out`, with the `extra` arguments; asserts success.
pub fn supervise_clamped_triplets(out: &Path, extra: &[&str]) -> Run {
    let g = repo(SUPERVISE_GOLDEN);
    let (pattern, limits) = (
        format!("{g}/clamped_triplets.json"),
        format!("{g}/clamped_triplets.limits.toml"),
    );
    let mut args = vec![
        "pattern",
        "supervise",
        &pattern,
        "--limits",
        &limits,
        "--out",
        s(out),
    ];
    args.extend_from_slice(extra);
    run_ok(&args)
}

/// [`simulate_to`] `dir` with `--record` and `extra` arguments: the trajectory CSV and
/// the MCAP recording.
pub fn simulate_recorded(dir: &Scratch, extra: &[&str]) -> (PathBuf, PathBuf) {
    let (out, rec) = (dir.out("t.csv"), dir.out("t.mcap"));
    let mut args = vec!["--record", s(&rec)];
    args.extend_from_slice(extra);
    simulate_to(&out, &args);
    (out, rec)
}
