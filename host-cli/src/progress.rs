//! The terminal's progress bars: the CLI's [`Reporter`] for myostim-host's progress
//! tasks. Installed only when standard error is a terminal and `--quiet` is off; a bar
//! shows the task, the fraction done, the rate and the time left, and is erased when
//! the task ends, so that nothing of it stays in the terminal or reaches a pipe or file.

use std::io::IsTerminal;
use std::sync::Mutex;

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use myostim_host::progress::{set_reporter, Reporter};

/// The bar of the task being done.
#[derive(Debug, Default)]
struct Bars {
    bar: Mutex<Option<ProgressBar>>,
}

impl Reporter for Bars {
    fn start(&self, label: &str, total: u64, unit: &'static str) {
        let template = format!(
            "{{msg}} [{{bar:30}}] {{pos}}/{{len}} {unit} {{percent:>3}}% ({{per_sec}}, {{eta}} left)"
        );
        let style = ProgressStyle::with_template(&template)
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("#>-");
        let bar = ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::stderr())
            .with_style(style)
            .with_message(label.to_string());
        if let Some(old) = self.lock().replace(bar) {
            old.finish_and_clear();
        }
    }

    fn set(&self, done: u64) {
        if let Some(b) = self.lock().as_ref() {
            b.set_position(done);
        }
    }

    fn finish(&self) {
        if let Some(b) = self.lock().take() {
            b.finish_and_clear();
        }
    }
}

impl Bars {
    fn lock(&self) -> std::sync::MutexGuard<'_, Option<ProgressBar>> {
        self.bar.lock().unwrap_or_else(|p| p.into_inner())
    }
}

/// Shows the host's progress tasks as bars on standard error, unless `quiet` or
/// standard error is not a terminal.
pub fn install(quiet: bool) {
    if !quiet && std::io::stderr().is_terminal() {
        set_reporter(Box::new(Bars::default()));
    }
}
