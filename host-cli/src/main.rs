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

/// An output `-` whose reader went away (`myostim … --out - | head`): as above.
fn closed_stdout(e: &anyhow::Error) -> bool {
    matches!(
        e.downcast_ref::<myostim_host::Error>(),
        Some(myostim_host::Error::Io { path, error, .. })
            if path.as_os_str() == "-" && error.kind() == std::io::ErrorKind::BrokenPipe
    )
}

fn main() -> ExitCode {
    quiet_on_broken_pipe();
    let cli = cli::Cli::parse();
    progress::install(cli.quiet);
    if let Err(e) = myostim_host::io::remove_temporaries_on_signal() {
        eprintln!("warning: {e}; an interrupted run may leave temporary files");
    }
    match cmd::run(&cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) if closed_stdout(&e) => ExitCode::from(141),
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
