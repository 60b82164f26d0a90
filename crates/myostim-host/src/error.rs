//! The host's error type: one enum with structured fields.

use std::path::PathBuf;

use myostim_core::knee::SimError;
use myostim_core::muscle::ParamError;
use myostim_core::pattern::PatternError;

/// Result with the host's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Everything that can go wrong on the host side. Each variant says what and where.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A file could not be read or written.
    #[error("{action} {}: {error}", path.display())]
    Io {
        /// "cannot read", "cannot write", …
        action: &'static str,
        /// The file.
        path: PathBuf,
        /// The OS error (part of this message, not a separate cause).
        error: std::io::Error,
    },
    /// A model file is not valid TOML of the expected form (unknown or missing keys,
    /// wrong types); the message carries the line and the key.
    #[error("model{}: {message}", fmt_origin(.origin))]
    ModelSyntax {
        /// Where the text came from (a path), if known.
        origin: Option<String>,
        /// The parser's message.
        message: String,
    },
    /// A model parameter is outside its range.
    #[error("model{}: {error}", fmt_origin(.origin))]
    ModelValue {
        /// Where the text came from (a path), if known.
        origin: Option<String>,
        /// Which parameter, its value and range.
        error: ParamError,
    },
    /// A pattern file is not valid JSON of the expected form.
    #[error("pattern{}: {message}", fmt_origin(.origin))]
    PatternSyntax {
        /// Where the text came from (a path), if known.
        origin: Option<String>,
        /// The parser's message (with line and column).
        message: String,
    },
    /// A pattern's content is invalid; the message names the channel, sample and value.
    #[error("pattern{}: {message}", fmt_origin(.origin))]
    PatternValue {
        /// Where the pattern came from (a path), if known.
        origin: Option<String>,
        /// What is wrong and where.
        message: String,
    },
    /// A pattern failed the core's validation.
    #[error("pattern{}: {}", fmt_origin(.origin), named_channel(.error, .channel))]
    PatternCore {
        /// Where the pattern came from (a path), if known.
        origin: Option<String>,
        /// The channel's name.
        channel: String,
        /// The core's finding (its channel index is the pattern's channel order).
        error: PatternError,
    },
    /// A limits file is not valid TOML of the expected form.
    #[error("limits{}: {message}", fmt_origin(.origin))]
    LimitsSyntax {
        /// Where the text came from (a path), if known.
        origin: Option<String>,
        /// The parser's message.
        message: String,
    },
    /// A limit is out of range.
    #[error("limits{}: {message}", fmt_origin(.origin))]
    LimitsValue {
        /// Where the text came from (a path), if known.
        origin: Option<String>,
        /// Which key, its value and range.
        message: String,
    },
    /// Device-form bytes were rejected.
    #[error("device pattern{}: {message}", fmt_origin(.origin))]
    Device {
        /// Where the bytes came from (a path), if known.
        origin: Option<String>,
        /// Why.
        message: String,
    },
    /// A pattern breaks the limits: every violation, one per line.
    #[error("pattern{}: {} violation(s) of the limits:\n{}", fmt_origin(.origin), .violations.len(), .violations.join("\n"))]
    Violations {
        /// Where the pattern came from (a path), if known.
        origin: Option<String>,
        /// Each violation (channel, sample, value, limit).
        violations: Vec<String>,
    },
    /// A simulation setting is invalid.
    #[error("simulation: {0}")]
    Settings(String),
    /// The device link failed: the port, and what went wrong (a refusal names its
    /// reason).
    #[error("device on {port}: {message}")]
    Link {
        /// The serial port (or "simulated device", "QEMU").
        port: String,
        /// What went wrong.
        message: String,
    },
    /// The simulation refused to start or stopped.
    #[error("simulation: {0}")]
    Simulation(SimError),
    /// A CSV or OpenSim table (recording, activation or length history) is malformed;
    /// the message names the line, the column and the value.
    #[error("table{}: {message}", fmt_origin(.origin))]
    Table {
        /// Where the table came from (a path), if known.
        origin: Option<String>,
        /// What is wrong and where.
        message: String,
    },
    /// A muscle-model setting or input (Hill, Ding, activation, fatigue) is invalid.
    #[error("muscle model: {0}")]
    Muscle(String),
    /// An inversion request is invalid (the unreachable parts of a valid request are
    /// reported in its result, not as an error).
    #[error("inversion: {0}")]
    Inversion(String),
    /// A synthesis request is invalid (non-convergence is a status, not an error).
    #[error("synthesis: {0}")]
    Synthesis(String),
    /// Identification cannot determine a parameter from the data, or its data are invalid.
    #[error("identification: {0}")]
    Identification(String),
    /// A co-actuation request or dataset is invalid.
    #[error("co-actuation: {0}")]
    Coactuation(String),
    /// A recording (MCAP) cannot be written or read.
    #[error("recording{}: {message}", fmt_origin(.origin))]
    Recording {
        /// Where the recording came from (a path), if known.
        origin: Option<String>,
        /// What is wrong.
        message: String,
    },
}

/// The core's message with its channel index replaced by the channel's name.
fn named_channel(e: &PatternError, name: &str) -> String {
    let text = e.to_string();
    match text.split_once(": ") {
        Some((head, rest)) if head.starts_with("channel ") => {
            let tail = head
                .split_once(", ")
                .map(|(_, t)| format!(", {t}"))
                .unwrap_or_default();
            format!("channel '{name}'{tail}: {rest}")
        }
        _ => text,
    }
}

fn fmt_origin(o: &Option<String>) -> String {
    match o {
        Some(p) => format!(" {p}"),
        None => String::new(),
    }
}

impl Error {
    /// Attaches the origin (a file path) to a model or pattern error that has none.
    pub fn with_origin(self, path: &std::path::Path) -> Self {
        let p = Some(path.display().to_string());
        match self {
            Error::ModelSyntax {
                origin: None,
                message,
            } => Error::ModelSyntax { origin: p, message },
            Error::ModelValue {
                origin: None,
                error,
            } => Error::ModelValue { origin: p, error },
            Error::PatternSyntax {
                origin: None,
                message,
            } => Error::PatternSyntax { origin: p, message },
            Error::PatternValue {
                origin: None,
                message,
            } => Error::PatternValue { origin: p, message },
            Error::PatternCore {
                origin: None,
                channel,
                error,
            } => Error::PatternCore {
                origin: p,
                channel,
                error,
            },
            Error::LimitsSyntax {
                origin: None,
                message,
            } => Error::LimitsSyntax { origin: p, message },
            Error::LimitsValue {
                origin: None,
                message,
            } => Error::LimitsValue { origin: p, message },
            Error::Device {
                origin: None,
                message,
            } => Error::Device { origin: p, message },
            Error::Violations {
                origin: None,
                violations,
            } => Error::Violations {
                origin: p,
                violations,
            },
            Error::Table {
                origin: None,
                message,
            } => Error::Table { origin: p, message },
            Error::Recording {
                origin: None,
                message,
            } => Error::Recording { origin: p, message },
            other => other,
        }
    }
}
