//! Progress of long steps, reported to whoever shows it (the CLI draws bars).
//!
//! A long computation opens a [`Task`] with a label, a total and a unit, and advances
//! it; the [`Reporter`] installed for the process (by [`set_reporter`], at most once)
//! hears of it. Without a reporter (a library call, Python) a task costs one atomic load.
//! Only the outermost task of a thread is reported: the simulations inside a synthesis
//! iteration or an identification step stay silent, so one bar shows at a time.

use std::cell::Cell;
use std::sync::OnceLock;

/// What hears of the tasks (the CLI's terminal bar). Calls come from the thread that
/// runs the task.
pub trait Reporter: Send + Sync {
    /// A task begins: `total` units of `unit` (e.g. "iterations", "cycles").
    fn start(&self, label: &str, total: u64, unit: &'static str);
    /// `done` of the total units are done.
    fn set(&self, done: u64);
    /// The task has ended (finished or abandoned by an error).
    fn finish(&self);
}

static REPORTER: OnceLock<Box<dyn Reporter>> = OnceLock::new();

thread_local! {
    /// How many tasks are open on this thread.
    static DEPTH: Cell<u32> = const { Cell::new(0) };
}

/// Installs the process's reporter; returns false (and keeps the first) if one is
/// installed already.
pub fn set_reporter(reporter: Box<dyn Reporter>) -> bool {
    REPORTER.set(reporter).is_ok()
}

/// A long step being done; reported if it is the outermost of its thread. Dropping it
/// ends it.
#[derive(Debug)]
pub struct Task {
    reported: bool,
    total: u64,
    /// The last `done` passed on, and the least change worth passing on.
    last: Cell<u64>,
    stride: u64,
}

impl Task {
    /// Begins a task of `total` units.
    pub fn start(label: &str, total: u64, unit: &'static str) -> Task {
        let depth = DEPTH.with(|d| {
            let v = d.get();
            d.set(v + 1);
            v
        });
        let reporter = REPORTER.get().filter(|_| depth == 0);
        if let Some(r) = reporter {
            r.start(label, total, unit);
        }
        Task {
            reported: reporter.is_some(),
            total,
            last: Cell::new(0),
            // About a thousand updates at most over the task.
            stride: (total / 1000).max(1),
        }
    }

    /// Whether this task is shown (so that a caller can skip work done only for it).
    pub fn reported(&self) -> bool {
        self.reported
    }

    /// `done` units are done (at most the total).
    pub fn set(&self, done: u64) {
        if !self.reported {
            return;
        }
        let done = done.min(self.total);
        if done.abs_diff(self.last.get()) >= self.stride || done == self.total {
            self.last.set(done);
            if let Some(r) = REPORTER.get() {
                r.set(done);
            }
        }
    }
}

impl Drop for Task {
    fn drop(&mut self) {
        DEPTH.with(|d| d.set(d.get().saturating_sub(1)));
        if self.reported {
            if let Some(r) = REPORTER.get() {
                r.finish();
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Mutex;
    use std::thread::ThreadId;

    /// What the reporter heard, by thread (other tests of this binary run tasks too).
    #[derive(Default)]
    struct Log(Mutex<Vec<(ThreadId, String)>>);

    impl Log {
        fn push(&self, s: String) {
            self.0
                .lock()
                .unwrap()
                .push((std::thread::current().id(), s));
        }
        fn of(&self, id: ThreadId) -> Vec<String> {
            let v = self.0.lock().unwrap();
            v.iter()
                .filter(|(t, _)| *t == id)
                .map(|(_, s)| s.clone())
                .collect()
        }
    }

    impl Reporter for &'static Log {
        fn start(&self, label: &str, total: u64, unit: &'static str) {
            self.push(format!("start {label} {total} {unit}"));
        }
        fn set(&self, done: u64) {
            self.push(format!("set {done}"));
        }
        fn finish(&self) {
            self.push("finish".into());
        }
    }

    #[test]
    fn only_the_outermost_task_of_a_thread_is_reported() {
        static LOG: OnceLock<Log> = OnceLock::new();
        let log: &'static Log = LOG.get_or_init(Log::default);
        assert!(set_reporter(Box::new(log)));
        {
            let outer = Task::start("outer", 2, "steps");
            assert!(outer.reported());
            {
                let inner = Task::start("inner", 5, "steps");
                assert!(!inner.reported());
                inner.set(3);
            }
            outer.set(1);
            outer.set(7);
        }
        assert_eq!(
            log.of(std::thread::current().id()),
            ["start outer 2 steps", "set 1", "set 2", "finish"]
        );
        // Another thread's first task is its own outermost.
        let other = std::thread::spawn(|| {
            Task::start("other", 1, "steps").set(1);
            std::thread::current().id()
        })
        .join()
        .unwrap();
        assert_eq!(log.of(other), ["start other 1 steps", "set 1", "finish"]);
    }
}
