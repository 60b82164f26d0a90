//! The `myostim` binary: parses the command line, calls myostim-host, reports. `main`
//! is the one place that turns an outcome into an exit code.

mod cli;
mod cmd;
mod progress;

use std::process::ExitCode;

use clap::Parser;

/// A reader that stops reading (`myostim … | head`) closes the pipe: `print!` then
/// panics with a broken pipe. That is not a failure of the command: exit quietly with
/// the status a shell gives a process ended by SIGPIPE (128 + 13); any other panic keeps
/// the default report.
fn quiet_on_broken_pipe() {
    let default = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        let msg = info
            .payload()
            .downcast_ref::<String>()
            .map(String::as_str)
            .or_else(|| info.payload().downcast_ref::<&str>().copied())
            .unwrap_or("");
        if msg.contains("Broken pipe") || msg.contains("os error 32") {
            std::process::exit(141);
        }
        default(info);
    }));
}

fn main() -> ExitCode {
    quiet_on_broken_pipe();
    let cli = cli::Cli::parse();
    match cmd::run(&cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            // Input text quoted in a message (names, file contents) may carry ESC or
            // a bidirectional override: shown escaped, never interpreted.
            eprintln!(
                "Error: {}",
                myostim_host::text::printable(&format!("{e:#}"))
            );
            ExitCode::from(1)
        }
    }
}
