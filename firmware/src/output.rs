//! The output stage behind a small trait, and the QEMU board's: a log of every pulse,
//! event and output state over semihosting, in a compact, exact form (integers, and the
//! events' values printed as the host prints them).
//!
//! Log lines (one per line, fields separated by commas):
//!
//! ```text
//! p,T,CH,W1,A1,GAP,W2,A2      a pulse: leading edge T (µs), channel, first phase width
//!                             (µs) and amplitude (µA), interphase gap (µs), second
//!                             phase width (µs) and amplitude (µA)
//! e,T,CH,NAME,REQ,APP,LIM,U  an event: time (µs), channel (empty: the device), reason,
//!                             requested, applied and limit values as the 16 hex digits
//!                             of their f64 bits, unit (as `myostim pattern supervise
//!                             --events` names them)
//! z,T,WHY                     every output driven to zero at T (µs): watchdog, estop,
//!                             panic
//! ```
//!
//! `firmware/log2csv.py` turns a log into the host's pulses and events CSV, which
//! `firmware/qemu-test.sh` compares with the host's byte for byte. Printing floats in
//! hex keeps them exact and keeps float formatting (16 KiB of code) out of the flash.

use core::fmt::Write;

use myostim_core::safety::{Event, Raw};
use myostim_core::stim::BiphasicPulse;

use crate::semihost::Stdout;

/// Why the outputs were driven to zero.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ZeroReason {
    /// The supervisor's watchdog tripped (the host link went silent).
    Watchdog,
    /// The emergency stop is latched.
    EmergencyStop,
    /// The firmware panicked.
    Panic,
}

impl ZeroReason {
    /// The name in the log.
    pub fn name(self) -> &'static str {
        match self {
            ZeroReason::Watchdog => "watchdog",
            ZeroReason::EmergencyStop => "estop",
            ZeroReason::Panic => "panic",
        }
    }
}

/// What drives the electrodes. A board's implementation arms its DAC and H-bridge
/// switches for each pulse; the QEMU board's logs it.
pub trait OutputStage {
    /// Delivers one pulse, exactly as the supervisor let it out.
    fn deliver(&mut self, pulse: &BiphasicPulse);
    /// Drives every output to zero at once (DAC at 0, switches open) and holds them
    /// there until the next [`OutputStage::deliver`].
    fn zero(&mut self, t_us: u64, why: ZeroReason);
}

/// A line buffer flushed to the host's standard output.
#[derive(Debug)]
pub struct Log {
    out: Stdout,
    buf: [u8; 512],
    len: usize,
}

impl Log {
    /// An empty log on the host's standard output.
    pub fn new() -> Self {
        Log {
            out: Stdout::open(),
            buf: [0; 512],
            len: 0,
        }
    }

    /// Sends what is buffered.
    pub fn flush(&mut self) {
        if let Some(b) = self.buf.get(..self.len) {
            self.out.write(b);
        }
        self.len = 0;
    }

    /// Appends one line (flushing first when the buffer could not take a long one).
    // Out of line: called from many places (flash).
    #[inline(never)]
    pub fn line(&mut self, args: core::fmt::Arguments<'_>) {
        self.part(args);
        self.push(b'\n');
    }

    /// Starts or continues a line without ending it (flushing first when the buffer
    /// could not take a long one).
    // Out of line: called from many places (flash).
    #[inline(never)]
    pub fn part(&mut self, args: core::fmt::Arguments<'_>) {
        if self.len + 256 > self.buf.len() {
            self.flush();
        }
        let _ = self.write_fmt(args);
    }

    /// Appends bytes as they are (a name from the command line: not checked for UTF-8,
    /// which would take half a KiB of flash).
    // Out of line: called from many places (flash).
    #[inline(never)]
    pub fn bytes(&mut self, b: &[u8]) {
        for &c in b {
            self.push(c);
        }
    }

    fn push(&mut self, b: u8) {
        if self.len >= self.buf.len() {
            self.flush();
        }
        if let Some(slot) = self.buf.get_mut(self.len) {
            *slot = b;
            self.len += 1;
        }
    }

    /// Logs an event: `e,T,CH,NAME,REQ,APP,LIM,UNIT`, the three values raw, as the
    /// supervisor recorded them (exact; `log2csv.py` turns them into f64 and prints them
    /// as the host does): `uN` a whole number, `sN` a signed one, `mN` thousandths, `xH`
    /// the bits of an f64 in 16 hex digits.
    pub fn event(&mut self, e: &Event) {
        let ch = Channel(e.channel);
        self.line(format_args!(
            "e,{},{},{},{},{},{},{}",
            e.t_us,
            ch,
            e.reason.name(),
            Tagged(e.requested_raw),
            Tagged(e.applied_raw),
            Tagged(e.limit_raw),
            e.reason.unit()
        ));
    }
}

impl Default for Log {
    fn default() -> Self {
        Log::new()
    }
}

impl Write for Log {
    fn write_str(&mut self, s: &str) -> core::fmt::Result {
        self.bytes(s.as_bytes());
        Ok(())
    }
}

/// An event's raw value with its tag (see [`Log::event`]).
struct Tagged(Raw);

impl core::fmt::Display for Tagged {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self.0 {
            Raw::Unsigned(n) => write!(f, "u{n}"),
            // Sign and magnitude: the digits of `i64`'s Display with `u64`'s code (the
            // `i64` formatter is 282 B of flash used nowhere else).
            Raw::Signed(n) => {
                let sign = if n < 0 { "-" } else { "" };
                write!(f, "s{sign}{}", n.unsigned_abs())
            }
            Raw::Milli(n) => write!(f, "m{n}"),
            Raw::Real(x) => write!(f, "x{:016x}", x.to_bits()),
        }
    }
}

/// A channel as the host's CSV writes it: the number, or nothing for the device.
struct Channel(Option<u8>);

impl core::fmt::Display for Channel {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self.0 {
            Some(c) => write!(f, "{c}"),
            None => Ok(()),
        }
    }
}

/// How many pulses (and events) one tick may queue before the log is written. A tick of
/// 1 ms sees at most one pulse per channel (a burst's pulses are >= 1 ms apart), so a
/// valid pattern needs at most 8; what does not fit is counted and reported with a `w`
/// line (the pulse itself was delivered: only its log line is lost, and the QEMU test
/// fails on any `w` line).
pub const QUEUE: usize = 32;

/// The QEMU board's output stage: every pulse into the log. Pulses are queued during the
/// tick and written after it, so that the measured tick does no formatting or host I/O
/// (a board's stage would arm its timer, DAC and switches here instead).
#[derive(Debug, Default)]
pub struct LoggedStage {
    queue: heapless::Vec<BiphasicPulse, QUEUE>,
    unlogged: u32,
    zeroed: Option<(u64, ZeroReason)>,
}

impl LoggedStage {
    /// Writes the queued pulses (and a zeroing) to the log.
    pub fn drain_into(&mut self, log: &mut Log) {
        for p in &self.queue {
            log.line(format_args!(
                "p,{},{},{},{},{},{},{}",
                p.t_us,
                p.channel,
                p.first.width_us,
                p.first.amplitude_ua,
                p.interphase_gap_us,
                p.second.width_us,
                p.second.amplitude_ua
            ));
        }
        self.queue.clear();
        if self.unlogged > 0 {
            log.line(format_args!("w,{} pulses not logged", self.unlogged));
            self.unlogged = 0;
        }
        if let Some((t, why)) = self.zeroed.take() {
            log.line(format_args!("z,{},{}", t, why.name()));
        }
    }
}

impl OutputStage for LoggedStage {
    fn deliver(&mut self, p: &BiphasicPulse) {
        if self.queue.push(*p).is_err() {
            self.unlogged = self.unlogged.saturating_add(1);
        }
    }

    fn zero(&mut self, t_us: u64, why: ZeroReason) {
        self.zeroed = Some((t_us, why));
    }
}

/// The events of one tick, queued as the pulses are.
#[derive(Debug, Default)]
pub struct EventQueue {
    queue: heapless::Vec<Event, QUEUE>,
    unlogged: u32,
}

impl EventQueue {
    /// Queues one event.
    pub fn push(&mut self, e: &Event) {
        if self.queue.push(*e).is_err() {
            self.unlogged = self.unlogged.saturating_add(1);
        }
    }

    /// Writes the queued events to the log.
    pub fn drain_into(&mut self, log: &mut Log) {
        for e in &self.queue {
            log.event(e);
        }
        self.queue.clear();
        if self.unlogged > 0 {
            log.line(format_args!("w,{} events not logged", self.unlogged));
            self.unlogged = 0;
        }
    }
}
