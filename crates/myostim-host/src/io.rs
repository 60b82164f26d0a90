//! File input and output with errors that name the file, and safe outputs.
//!
//! What an output path names decides how it is written:
//!
//! * a regular file, or a path that does not exist yet: the content goes to a temporary
//!   file beside it (`.NAME.tmp-PID-N`), which is flushed and renamed over the path, so
//!   that the path holds either its old content or the whole new one;
//! * a character device, a FIFO or a socket (`/dev/null`, `/dev/stdout`, a named pipe):
//!   written in place, never replaced;
//! * `-`: standard output;
//! * a symbolic link: followed; the file it points to is written as above (the link
//!   stays a link);
//! * a directory of outputs ([`Outputs::dir`]): filled as a temporary sibling directory
//!   that is renamed whole.
//!
//! [`Outputs`] makes several outputs all-or-nothing: every one is prepared (temporary
//! files written, device content held in memory) before any is put in place, and an
//! [`Outputs`] dropped without [`Outputs::commit`] removes its temporaries. The
//! temporaries that exist at any moment are listed in-process, so that
//! [`remove_temporaries_on_signal`] can remove them on SIGINT or SIGTERM; one left by a
//! killed run (SIGKILL) carries its process id in its name, and the next output written
//! to the same path removes it once no process of that id runs.

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Mutex;

use crate::{Error, Result};

/// Reads a whole UTF-8 text file.
pub fn read_text(path: &Path) -> Result<String> {
    fs::read_to_string(path).map_err(|error| Error::Io {
        action: "cannot read",
        path: path.to_path_buf(),
        error,
    })
}

/// The temporaries of this process that exist now (files or directories).
static LIVE: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());
/// Numbers the temporaries of this process (two outputs to one directory at once).
static SEQUENCE: AtomicU64 = AtomicU64::new(0);

fn live() -> std::sync::MutexGuard<'static, Vec<PathBuf>> {
    LIVE.lock().unwrap_or_else(|p| p.into_inner())
}

fn register(path: &Path) {
    live().push(path.to_path_buf());
}

fn unregister(path: &Path) {
    live().retain(|p| p != path);
}

/// Removes a temporary file or directory and forgets it.
fn discard(path: &Path) {
    if path.is_dir() {
        let _ = fs::remove_dir_all(path);
    } else {
        let _ = fs::remove_file(path);
    }
    unregister(path);
}

/// The prefix of the temporaries of `path`'s file name: `.NAME.tmp-`.
fn temp_prefix(path: &Path) -> String {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "output".into());
    format!(".{name}.tmp-")
}

fn sibling(path: &Path, name: String) -> PathBuf {
    match path.parent() {
        Some(dir) if !dir.as_os_str().is_empty() => dir.join(name),
        _ => PathBuf::from(name),
    }
}

/// A new temporary name beside `path`: `.NAME.tmp-PID-N`.
fn temp_path(path: &Path) -> PathBuf {
    let n = SEQUENCE.fetch_add(1, Ordering::Relaxed);
    sibling(
        path,
        format!("{}{}-{n}", temp_prefix(path), std::process::id()),
    )
}

/// The process id in a temporary's name (`.NAME.tmp-PID-N`), if it is one of `path`'s.
fn temp_owner(path: &Path, entry: &str) -> Option<u32> {
    let rest = entry.strip_prefix(&temp_prefix(path))?;
    let (pid, n) = rest.split_once('-')?;
    if pid.is_empty() || n.is_empty() || !n.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    pid.parse().ok()
}

/// Whether a process of this id runs (Linux: `/proc/PID`). Where that cannot be told,
/// it is taken to run, so that nothing of another run is ever removed.
fn process_runs(pid: u32) -> bool {
    if !Path::new("/proc/self").exists() {
        return true;
    }
    Path::new("/proc").join(pid.to_string()).exists()
}

/// Removes the temporaries of `path` left by runs that no longer exist (a SIGKILL or a
/// power cut between writing and renaming). Returns how many were removed.
pub fn remove_stale_temporaries(path: &Path) -> usize {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let Ok(entries) = fs::read_dir(&dir) else {
        return 0;
    };
    let mut removed = 0;
    for entry in entries.flatten() {
        let name = entry.file_name().to_string_lossy().into_owned();
        let Some(pid) = temp_owner(path, &name) else {
            continue;
        };
        if pid == std::process::id() || process_runs(pid) {
            continue;
        }
        let p = entry.path();
        let gone = if entry.file_type().is_ok_and(|t| t.is_dir()) {
            fs::remove_dir_all(&p)
        } else {
            fs::remove_file(&p)
        };
        if gone.is_ok() {
            removed += 1;
        }
    }
    removed
}

/// On SIGINT or SIGTERM, removes this process's temporaries and exits with 128 + the
/// signal's number (130, 143), as a shell reports a process the signal ended. For
/// programs (the CLI); a library embedding (Python) keeps its own signal handling.
pub fn remove_temporaries_on_signal() -> Result<()> {
    use signal_hook::consts::{SIGINT, SIGTERM};
    let mut signals =
        signal_hook::iterator::Signals::new([SIGINT, SIGTERM]).map_err(|error| Error::Io {
            action: "cannot install the signal handler for",
            path: PathBuf::from("SIGINT/SIGTERM"),
            error,
        })?;
    std::thread::spawn(move || {
        if let Some(signal) = signals.forever().next() {
            let mut temps = live();
            for p in temps.drain(..) {
                if p.is_dir() {
                    let _ = fs::remove_dir_all(&p);
                } else {
                    let _ = fs::remove_file(&p);
                }
            }
            std::process::exit(128 + signal);
        }
    });
    Ok(())
}

/// What an output path names, with symbolic links followed.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Target {
    /// Standard output (`-`).
    Stdout,
    /// A character device, FIFO or socket: written in place.
    Device(PathBuf),
    /// A regular file or a new path (the link's target, for a link): temporary + rename.
    File(PathBuf),
    /// An existing directory.
    Directory(PathBuf),
}

/// Follows `path` through symbolic links (a dangling link gives the path it points to).
fn resolve(path: &Path) -> std::io::Result<PathBuf> {
    let mut p = path.to_path_buf();
    for _ in 0..40 {
        match fs::symlink_metadata(&p) {
            Ok(m) if m.file_type().is_symlink() => {
                let to = fs::read_link(&p)?;
                p = if to.is_absolute() {
                    to
                } else {
                    sibling(&p, String::new()).join(to)
                };
            }
            _ => return Ok(p),
        }
    }
    Err(std::io::Error::other("too many levels of symbolic links"))
}

/// What `path` names now.
pub fn target(path: &Path) -> Result<Target> {
    if path.as_os_str() == "-" {
        return Ok(Target::Stdout);
    }
    let io = |error| Error::Io {
        action: "cannot write",
        path: path.to_path_buf(),
        error,
    };
    let real = resolve(path).map_err(io)?;
    match fs::metadata(&real) {
        Ok(m) if m.is_dir() => Ok(Target::Directory(real)),
        Ok(m) if m.is_file() => Ok(Target::File(real)),
        Ok(_) => Ok(Target::Device(real)),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(Target::File(real)),
        Err(e) => Err(io(e)),
    }
}

/// `path` with its directory made absolute and free of links (for comparing paths that
/// do not exist yet).
fn canonical(path: &Path) -> PathBuf {
    if let Ok(p) = fs::canonicalize(path) {
        return p;
    }
    match (path.parent(), path.file_name()) {
        (Some(dir), Some(name)) => {
            let dir = if dir.as_os_str().is_empty() {
                Path::new(".")
            } else {
                dir
            };
            fs::canonicalize(dir)
                .map(|d| d.join(name))
                .unwrap_or_else(|_| path.to_path_buf())
        }
        _ => path.to_path_buf(),
    }
}

/// The identity of an existing file (device and inode), to tell two names of one file.
fn identity(path: &Path) -> Option<(u64, u64)> {
    use std::os::unix::fs::MetadataExt;
    fs::metadata(path).ok().map(|m| (m.dev(), m.ino()))
}

/// Refuses, before anything runs, an output that names one of the inputs or the same
/// path as another output (`-` and the `--json` summary both name standard output).
/// `inputs` and `outputs` pair an option's name (as the message shows it) with its path;
/// a character device other than standard output may be named twice (`/dev/null`).
pub fn check_outputs(inputs: &[(&str, &Path)], outputs: &[(&str, &Path)]) -> Result<()> {
    let refuse = |path: &Path, message: String| Error::Io {
        action: "refusing to write",
        path: path.to_path_buf(),
        error: std::io::Error::new(std::io::ErrorKind::InvalidInput, message),
    };
    let mut seen: Vec<(&str, &Path, Target)> = Vec::new();
    for &(option, path) in outputs {
        let t = target(path)?;
        if let Target::File(real) | Target::Directory(real) = &t {
            for &(in_option, input) in inputs {
                let same = match (identity(real), identity(input)) {
                    (Some(a), Some(b)) => a == b,
                    _ => false,
                };
                if same {
                    return Err(refuse(
                        path,
                        format!(
                            "{option} names the input {in_option} ({}); write to another path",
                            input.display()
                        ),
                    ));
                }
            }
        }
        for (other_option, other_path, other) in &seen {
            let same = match (&t, other) {
                (Target::Stdout, Target::Stdout) => true,
                (Target::Device(_), Target::Device(_)) => false,
                (
                    Target::File(a) | Target::Directory(a),
                    Target::File(b) | Target::Directory(b),
                ) => {
                    canonical(a) == canonical(b)
                        || identity(a).is_some_and(|i| Some(i) == identity(b))
                }
                _ => false,
            };
            if same {
                return Err(refuse(
                    path,
                    format!(
                        "{option} and {other_option} name the same output ({}); give each its own",
                        other_path.display()
                    ),
                ));
            }
        }
        seen.push((option, path, t));
    }
    Ok(())
}

#[derive(Debug)]
enum Item {
    /// A temporary file or directory, renamed over `target` at commit.
    Staged { tmp: PathBuf, target: PathBuf },
    /// Content for a device or standard output, written at commit.
    Direct { target: Target, bytes: Vec<u8> },
}

/// Outputs written all or nothing: [`Outputs::file`] and [`Outputs::dir`] prepare them,
/// [`Outputs::commit`] puts them in place; dropped before, it removes what it prepared.
#[derive(Debug, Default)]
pub struct Outputs {
    items: Vec<Item>,
}

impl Outputs {
    /// No outputs yet.
    pub fn new() -> Self {
        Outputs::default()
    }

    /// Prepares the output `path` with the content `write` gives: a temporary file beside
    /// a regular file or new path, memory for a device or `-`.
    pub fn file(
        &mut self,
        path: &Path,
        write: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
    ) -> Result<()> {
        let fail = |error| Error::Io {
            action: "cannot write",
            path: path.to_path_buf(),
            error,
        };
        match target(path)? {
            Target::Directory(_) => Err(fail(std::io::Error::new(
                std::io::ErrorKind::IsADirectory,
                "is a directory (give a file name)",
            ))),
            t @ (Target::Stdout | Target::Device(_)) => {
                let mut bytes = Vec::new();
                write(&mut bytes).map_err(fail)?;
                self.items.push(Item::Direct { target: t, bytes });
                Ok(())
            }
            Target::File(real) => {
                remove_stale_temporaries(&real);
                let tmp = temp_path(&real);
                let permissions = fs::metadata(&real).ok().map(|m| m.permissions());
                register(&tmp);
                let result = (|| -> std::io::Result<()> {
                    let file = fs::File::create(&tmp)?;
                    let mut w = std::io::BufWriter::new(file);
                    write(&mut w)?;
                    let file = w.into_inner().map_err(|e| e.into_error())?;
                    file.sync_all()?;
                    if let Some(p) = permissions {
                        fs::set_permissions(&tmp, p)?;
                    }
                    Ok(())
                })();
                match result {
                    Ok(()) => {
                        self.items.push(Item::Staged { tmp, target: real });
                        Ok(())
                    }
                    Err(e) => {
                        discard(&tmp);
                        Err(fail(e))
                    }
                }
            }
        }
    }

    /// Prepares the output directory `path`: returns a new, empty temporary directory
    /// beside it to fill, which [`Outputs::commit`] renames to `path`. An existing `path`
    /// is replaced only if it holds nothing but regular files named in `written` (the
    /// files of an earlier run of the same command); anything else there is refused.
    pub fn dir(&mut self, path: &Path, written: &[&str]) -> Result<PathBuf> {
        let refuse = |message: String| Error::Io {
            action: "refusing to write",
            path: path.to_path_buf(),
            error: std::io::Error::new(std::io::ErrorKind::AlreadyExists, message),
        };
        let real = match target(path)? {
            Target::Stdout | Target::Device(_) => {
                return Err(refuse(
                    "an output directory must be a directory path, not a device or '-'".into(),
                ))
            }
            Target::Directory(real) => {
                let entries = fs::read_dir(&real).map_err(|error| Error::Io {
                    action: "cannot read",
                    path: path.to_path_buf(),
                    error,
                })?;
                for entry in entries.flatten() {
                    let name = entry.file_name().to_string_lossy().into_owned();
                    let regular = entry.file_type().is_ok_and(|t| t.is_file());
                    if !regular || !written.contains(&name.as_str()) {
                        return Err(refuse(format!(
                            "it exists and holds {name}, which this command does not write; \
                             give a new or empty directory"
                        )));
                    }
                }
                real
            }
            Target::File(real) if real.exists() => {
                return Err(refuse("it is a file, not a directory".into()))
            }
            Target::File(real) => real,
        };
        remove_stale_temporaries(&real);
        let tmp = temp_path(&real);
        register(&tmp);
        if let Err(error) = fs::create_dir(&tmp) {
            unregister(&tmp);
            return Err(Error::Io {
                action: "cannot create",
                path: tmp,
                error,
            });
        }
        self.items.push(Item::Staged {
            tmp: tmp.clone(),
            target: real,
        });
        Ok(tmp)
    }

    /// Puts every prepared output in place: first the devices and standard output are
    /// written (a failure there leaves every file path untouched), then the temporaries
    /// are renamed.
    pub fn commit(mut self) -> Result<()> {
        let items = std::mem::take(&mut self.items);
        let (direct, staged): (Vec<Item>, Vec<Item>) = items
            .into_iter()
            .partition(|i| matches!(i, Item::Direct { .. }));
        // Kept in `self` so that a failure below removes them.
        self.items = staged;
        for item in direct {
            if let Item::Direct { target, bytes } = item {
                write_direct(&target, &bytes)?;
            }
        }
        while !self.items.is_empty() {
            let Item::Staged { tmp, target } = self.items.remove(0) else {
                continue;
            };
            let renamed = if tmp.is_dir() && target.is_dir() {
                replace_dir(&tmp, &target)
            } else {
                fs::rename(&tmp, &target)
            };
            if let Err(error) = renamed {
                discard(&tmp);
                return Err(Error::Io {
                    action: "cannot write",
                    path: target,
                    error,
                });
            }
            unregister(&tmp);
        }
        Ok(())
    }
}

impl Drop for Outputs {
    fn drop(&mut self) {
        for item in self.items.drain(..) {
            if let Item::Staged { tmp, .. } = item {
                discard(&tmp);
            }
        }
    }
}

/// Replaces the directory `target` by `tmp`: the old one is moved aside under a
/// temporary name (so that a killed run's is recognised), then removed.
fn replace_dir(tmp: &Path, target: &Path) -> std::io::Result<()> {
    let old = temp_path(target);
    register(&old);
    let r = fs::rename(target, &old).and_then(|()| {
        fs::rename(tmp, target).inspect_err(|_| {
            let _ = fs::rename(&old, target);
        })
    });
    if r.is_ok() {
        let _ = fs::remove_dir_all(&old);
    }
    unregister(&old);
    r
}

fn write_direct(target: &Target, bytes: &[u8]) -> Result<()> {
    match target {
        Target::Stdout => {
            let mut out = std::io::stdout().lock();
            out.write_all(bytes)
                .and_then(|()| out.flush())
                .map_err(|error| Error::Io {
                    action: "cannot write",
                    path: PathBuf::from("-"),
                    error,
                })
        }
        Target::Device(path) | Target::File(path) | Target::Directory(path) => {
            fs::OpenOptions::new()
                .write(true)
                .open(path)
                .and_then(|mut f| f.write_all(bytes).and_then(|()| f.flush()))
                .map_err(|error| Error::Io {
                    action: "cannot write",
                    path: path.clone(),
                    error,
                })
        }
    }
}

/// Writes the one output `path` safely (see the module's documentation): on any failure
/// `path` is left as it was (absent or with its old content) and no temporary remains.
pub fn write_atomic(
    path: &Path,
    write: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
) -> Result<()> {
    let mut o = Outputs::new();
    o.file(path, write)?;
    o.commit()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("myostim-io-{name}-{}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        fs::create_dir_all(&dir).unwrap();
        dir
    }

    #[test]
    fn failed_write_leaves_nothing_behind() {
        let dir = scratch("fail");
        let out = dir.join("out.csv");
        let r = write_atomic(&out, |w| {
            w.write_all(b"half")?;
            Err(std::io::Error::other("boom"))
        });
        assert!(r.is_err());
        assert!(!out.exists());
        assert_eq!(
            fs::read_dir(&dir).unwrap().count(),
            0,
            "temporary file left behind"
        );
        write_atomic(&out, |w| w.write_all(b"whole")).unwrap();
        assert_eq!(fs::read_to_string(&out).unwrap(), "whole");
        assert!(
            !live().iter().any(|p| p.starts_with(&dir)),
            "temporary still listed"
        );
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn outputs_are_all_or_nothing() {
        let dir = scratch("all");
        let (a, b) = (dir.join("a.csv"), dir.join("b.csv"));
        fs::write(&a, "old").unwrap();
        let mut o = Outputs::new();
        o.file(&a, |w| w.write_all(b"new a")).unwrap();
        assert!(o.file(&b, |_| Err(std::io::Error::other("boom"))).is_err());
        drop(o);
        assert_eq!(fs::read_to_string(&a).unwrap(), "old");
        assert!(!b.exists());
        assert_eq!(fs::read_dir(&dir).unwrap().count(), 1, "temporaries left");
        let mut o = Outputs::new();
        o.file(&a, |w| w.write_all(b"new a")).unwrap();
        o.file(&b, |w| w.write_all(b"new b")).unwrap();
        o.commit().unwrap();
        assert_eq!(fs::read_to_string(&a).unwrap(), "new a");
        assert_eq!(fs::read_to_string(&b).unwrap(), "new b");
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_symlink_is_followed_and_stays_a_link() {
        let dir = scratch("link");
        let (real, link) = (dir.join("real.txt"), dir.join("link.txt"));
        fs::write(&real, "old").unwrap();
        std::os::unix::fs::symlink("real.txt", &link).unwrap();
        write_atomic(&link, |w| w.write_all(b"new")).unwrap();
        assert!(fs::symlink_metadata(&link)
            .unwrap()
            .file_type()
            .is_symlink());
        assert_eq!(fs::read_to_string(&real).unwrap(), "new");
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_directory_is_renamed_whole_and_foreign_content_refused() {
        let dir = scratch("dir");
        let out = dir.join("out");
        let mut o = Outputs::new();
        let tmp = o.dir(&out, &["x.csv"]).unwrap();
        fs::write(tmp.join("x.csv"), "1").unwrap();
        assert!(!out.exists(), "visible before the commit");
        o.commit().unwrap();
        assert_eq!(fs::read_to_string(out.join("x.csv")).unwrap(), "1");
        // A second run replaces it whole.
        let mut o = Outputs::new();
        let tmp = o.dir(&out, &["x.csv"]).unwrap();
        fs::write(tmp.join("x.csv"), "2").unwrap();
        o.commit().unwrap();
        assert_eq!(fs::read_to_string(out.join("x.csv")).unwrap(), "2");
        assert_eq!(fs::read_dir(&dir).unwrap().count(), 1, "temporaries left");
        // A file the command does not write is kept: the directory is refused.
        fs::write(out.join("notes.txt"), "mine").unwrap();
        let e = Outputs::new()
            .dir(&out, &["x.csv"])
            .unwrap_err()
            .to_string();
        assert!(e.contains("notes.txt"), "{e}");
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn stale_temporaries_of_dead_processes_are_removed() {
        let dir = scratch("stale");
        let out = dir.join("out.csv");
        // A process id above Linux's largest (2^22) runs nowhere.
        let dead = dir.join(".out.csv.tmp-4194999-0");
        let mine = dir.join(format!(".out.csv.tmp-{}-77", std::process::id()));
        let other = dir.join(".out.csv.tmp-notes");
        for p in [&dead, &mine, &other] {
            fs::write(p, "x").unwrap();
        }
        write_atomic(&out, |w| w.write_all(b"new")).unwrap();
        assert!(!dead.exists(), "stale temporary kept");
        assert!(
            mine.exists() && other.exists(),
            "removed a live or foreign file"
        );
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn an_output_naming_an_input_or_another_output_is_refused() {
        let dir = scratch("check");
        let (input, out) = (dir.join("in.json"), dir.join("out.csv"));
        fs::write(&input, "{}").unwrap();
        let link = dir.join("alias.json");
        std::os::unix::fs::symlink(&input, &link).unwrap();
        let e = check_outputs(&[("FILE", &input)], &[("--out", &link)])
            .unwrap_err()
            .to_string();
        assert!(e.contains("--out names the input FILE"), "{e}");
        let e = check_outputs(&[], &[("--out", &out), ("--events", &out)])
            .unwrap_err()
            .to_string();
        assert!(e.contains("--events and --out name the same output"), "{e}");
        let dash = Path::new("-");
        assert!(check_outputs(&[], &[("--out", dash), ("--json", dash)]).is_err());
        let null = Path::new("/dev/null");
        check_outputs(&[("FILE", &input)], &[("--out", null), ("--events", null)]).unwrap();
        check_outputs(&[("FILE", &input)], &[("--out", &out)]).unwrap();
        fs::remove_dir_all(&dir).unwrap();
    }
}
