//! A small progress indicator on standard error: shown only when standard error is a
//! terminal, `--quiet` is off, and the work has lasted more than a second; erased when
//! the work ends, so that nothing of it stays in the terminal or reaches a pipe or file.

use std::io::{IsTerminal, Write};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// Shows `label`, the elapsed time and, when known, a bar of the fraction done.
#[derive(Debug)]
pub struct Progress {
    state: Option<(Arc<Shared>, JoinHandle<()>)>,
}

#[derive(Debug)]
struct Shared {
    done: AtomicBool,
    /// The fraction done, as f64 bits; NaN: unknown.
    fraction: AtomicU64,
}

const WIDTH: usize = 30;

impl Progress {
    /// Starts the indicator (a no-op when `quiet` or standard error is not a terminal).
    pub fn start(label: &str, quiet: bool) -> Self {
        if quiet || !std::io::stderr().is_terminal() {
            return Progress { state: None };
        }
        let shared = Arc::new(Shared {
            done: AtomicBool::new(false),
            fraction: AtomicU64::new(f64::NAN.to_bits()),
        });
        let s = Arc::clone(&shared);
        let label = label.to_string();
        let handle = std::thread::spawn(move || {
            let start = Instant::now();
            let mut shown = false;
            while !s.done.load(Ordering::Relaxed) {
                std::thread::sleep(Duration::from_millis(100));
                let t = start.elapsed().as_secs_f64();
                if t < 1.0 || s.done.load(Ordering::Relaxed) {
                    continue;
                }
                let f = f64::from_bits(s.fraction.load(Ordering::Relaxed));
                let line = if f.is_finite() {
                    let n = ((f.clamp(0.0, 1.0)) * WIDTH as f64).round() as usize;
                    format!(
                        "{label} [{}{}] {:3.0}% {t:.1} s",
                        "#".repeat(n),
                        "-".repeat(WIDTH - n),
                        100.0 * f
                    )
                } else {
                    let spin = ["|", "/", "-", "\\"][(t * 10.0) as usize % 4];
                    format!("{label} {spin} {t:.1} s")
                };
                let mut e = std::io::stderr().lock();
                let _ = write!(e, "\r\x1b[2K{line}");
                let _ = e.flush();
                shown = true;
            }
            if shown {
                let mut e = std::io::stderr().lock();
                let _ = write!(e, "\r\x1b[2K");
                let _ = e.flush();
            }
        });
        Progress {
            state: Some((shared, handle)),
        }
    }

    /// Sets the fraction done (0–1).
    #[allow(dead_code)] // for commands that know their fraction (synthesis iterations)
    pub fn set(&self, fraction: f64) {
        if let Some((s, _)) = &self.state {
            s.fraction.store(fraction.to_bits(), Ordering::Relaxed);
        }
    }

    /// Ends and erases the indicator.
    pub fn finish(mut self) {
        self.stop();
    }

    fn stop(&mut self) {
        if let Some((s, h)) = self.state.take() {
            s.done.store(true, Ordering::Relaxed);
            let _ = h.join();
        }
    }
}

impl Drop for Progress {
    fn drop(&mut self) {
        self.stop();
    }
}
