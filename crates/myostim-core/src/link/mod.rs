//! The device link: how a host drives the stimulator over a serial port, in `no_std`
//! without an allocator, so that the host and the firmware share one implementation.
//!
//! * [`frame`]: frames (COBS, CRC-32) and their incremental decoder.
//! * The messages: [`Request`] (host → device, each with a sequence number, each
//!   answered by a [`Report::Ack`] or a [`Report::Refused`] with a typed [`Refusal`])
//!   and the device's [`Report`]s, which also carry the telemetry: every pulse the
//!   supervisor let out, every safety event, the end of each run, numbered so that the
//!   host sees a loss.
//! * [`LinkDevice`]: the stimulator's side, a state machine that owns two pattern
//!   buffers (what plays and what is being uploaded) and plays through the core's
//!   [`crate::stimulator::Player`] and safety supervisor, with bounded work per tick.
//!
//! The protocol is documented for both sides in `docs/link.md` of the project.

pub mod device;
pub mod frame;

pub use device::{LinkDevice, Outputs, TxSink, RX_BYTES_PER_TICK, TICK_US};

use crate::safety::{ChannelLimits, Event, Raw, Reason};
use crate::stim::BiphasicPulse;

/// The protocol version this code speaks ([`Command::Hello`], [`Info::protocol`]).
pub const PROTOCOL_VERSION: u16 = 1;
/// The most bytes of pattern data one [`Command::Chunk`] carries.
pub const MAX_CHUNK: usize = 64;
/// The largest device-form pattern an upload may announce (bytes).
pub const MAX_UPLOAD: u32 = 16 * 1024;
/// The sequence number of the emergency stop: always 0, so that its frame is one fixed
/// byte string ([`estop_frame`]) whatever was sent before it (other requests number
/// from 1, wrapping past 65,535 to 1).
pub const ESTOP_SEQ: u16 = 0;

/// A request from the host.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Request<'a> {
    /// The request's number: the answer carries it; a request with the number of the
    /// last one handled is a retransmission, answered again without being executed
    /// again.
    pub seq: u16,
    /// What to do.
    #[serde(borrow)]
    pub command: Command<'a>,
}

/// What the host asks for.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum Command<'a> {
    /// Opens a session: the host's protocol version. Answered by [`Reply::Info`], or
    /// refused with [`Refusal::Protocol`] when the versions differ.
    Hello {
        /// The host's [`PROTOCOL_VERSION`].
        protocol: u16,
    },
    /// The device's limits for one channel (its built-in ones tightened by the host's):
    /// [`Reply::ChannelLimits`].
    GetChannelLimits {
        /// Channel (0–7).
        channel: u8,
    },
    /// The device-wide limits: [`Reply::DeviceLimits`].
    GetDeviceLimits,
    /// The device's state and counters: [`Reply::Status`].
    Status,
    /// Starts an upload of `len` bytes of a device-form pattern into the buffer that
    /// does not play (an upload already under way is abandoned).
    Begin {
        /// The device form's length (bytes), CRC included.
        len: u32,
    },
    /// The next piece of the upload.
    Chunk {
        /// Where it starts in the device form (bytes): the bytes received so far.
        offset: u32,
        /// At most [`MAX_CHUNK`] bytes.
        #[serde(borrow)]
        data: &'a [u8],
    },
    /// Ends the upload: the whole pattern is checked (CRC, version, content, limits)
    /// and, if it passes, becomes the pattern that [`Command::Start`] plays. Refused
    /// while a pattern plays.
    Commit,
    /// Plays the committed pattern from its start.
    Start,
    /// Stops playing (outputs to zero).
    Stop,
    /// Emergency stop: outputs to zero at once; latched until [`Command::Rearm`].
    EmergencyStop,
    /// Clears a latched emergency stop or a watchdog trip (outputs stay at zero until
    /// the next [`Command::Start`]).
    Rearm,
    /// Feeds the watchdog.
    Heartbeat,
    /// Tightens one channel's limits (each value the stricter of the device's and
    /// these): limits can never be loosened over the link. Refused while playing.
    TightenChannel {
        /// Channel (0–7).
        channel: u8,
        /// The limits asked for.
        limits: ChannelLimits,
    },
    /// Tightens the device-wide limits, as [`Command::TightenChannel`].
    TightenDevice {
        /// The limits asked for.
        limits: DeviceLimits,
    },
}

impl Command<'_> {
    /// Handled in the tick it is received even when a pulse is due (the others wait
    /// for a tick without one).
    pub fn is_urgent(&self) -> bool {
        matches!(
            self,
            Command::EmergencyStop | Command::Stop | Command::Heartbeat | Command::Status
        )
    }
}

/// The device-wide part of [`crate::safety::Limits`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct DeviceLimits {
    /// Channels in use.
    pub channel_count: u8,
    /// The watchdog's timeout (µs).
    pub watchdog_timeout_us: u32,
    /// Smallest gap between pulses of different channels (µs).
    pub min_channel_gap_us: u32,
    /// Most scheduling delay (µs).
    pub max_schedule_delay_us: u32,
}

/// What the device says.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum Report {
    /// The request `seq` was carried out.
    Ack {
        /// The request's number.
        seq: u16,
        /// What it gave.
        reply: Reply,
    },
    /// The request `seq` was refused; nothing changed.
    Refused {
        /// The request's number.
        seq: u16,
        /// Why.
        reason: Refusal,
    },
    /// Telemetry: a pulse the supervisor let out.
    Pulse {
        /// The telemetry record's number (pulses, events and ends together, from 0).
        n: u32,
        /// The pulse (time on the pattern's clock, µs).
        pulse: BiphasicPulse,
    },
    /// Telemetry: a clamp, refusal or trip of the supervisor.
    Event {
        /// The telemetry record's number.
        n: u32,
        /// The event.
        event: WireEvent,
    },
    /// Telemetry: a run ended.
    Ended {
        /// The telemetry record's number.
        n: u32,
        /// When, on the pattern's clock (µs).
        t_us: u64,
        /// Why.
        why: EndReason,
        /// Pulses emitted in the run.
        emitted: u64,
    },
    /// Telemetry records the device could not queue (its queue was full); numbers
    /// `n - count .. n` are lost.
    Lost {
        /// The number of the first record after the loss.
        n: u32,
        /// How many.
        count: u32,
    },
}

/// The result of a request carried out.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum Reply {
    /// Done, nothing to tell.
    Done,
    /// The answer to [`Command::Hello`].
    Info(Info),
    /// One channel's limits.
    ChannelLimits {
        /// Channel.
        channel: u8,
        /// Its limits.
        limits: ChannelLimits,
    },
    /// The device-wide limits.
    DeviceLimits(DeviceLimits),
    /// The state and counters.
    Status(Status),
    /// A chunk was taken.
    Received {
        /// Bytes of the upload received so far.
        received: u32,
    },
    /// An upload was committed.
    Committed {
        /// Its channels.
        channels: u8,
        /// Its samples.
        samples: u16,
        /// Its end (µs).
        end_us: u64,
    },
    /// A run started.
    Started {
        /// The telemetry number its first record will have.
        n: u32,
    },
}

/// What the device is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Info {
    /// The protocol version it speaks.
    pub protocol: u16,
    /// Its firmware's version (major, minor, patch).
    pub firmware: [u8; 3],
    /// Output channels.
    pub channels: u8,
    /// The most samples a pattern may have.
    pub max_samples: u16,
    /// The most bytes per chunk.
    pub max_chunk: u16,
    /// The largest upload (bytes).
    pub max_upload: u32,
    /// Its tick (µs).
    pub tick_us: u32,
}

/// Where the device is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum State {
    /// No pattern committed.
    Empty,
    /// A pattern committed, not playing.
    Ready,
    /// Playing.
    Running,
    /// The emergency stop is latched (until [`Command::Rearm`]).
    EmergencyStopped,
    /// The watchdog tripped (until [`Command::Rearm`]).
    WatchdogTripped,
}

/// The device's state and counters.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Status {
    /// Where it is.
    pub state: State,
    /// The device's clock (µs since power-up, a tick at a time).
    pub now_us: u64,
    /// The playing run's clock, or where the last run ended on it (µs).
    pub run_us: u64,
    /// Pulses emitted in the current (or last) run.
    pub emitted: u64,
    /// Telemetry records sent so far (the next one's number).
    pub telemetry: u32,
    /// Telemetry records lost (queue full).
    pub lost: u32,
    /// Frames received with a valid CRC.
    pub frames: u32,
    /// Frames dropped (bad COBS, too long, too short, bad CRC).
    pub dropped: u32,
    /// Bytes of the upload under way received so far.
    pub upload_received: u32,
}

/// Why a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum EndReason {
    /// The pattern played to its end.
    Finished,
    /// [`Command::Stop`].
    Stopped,
    /// [`Command::EmergencyStop`].
    EmergencyStop,
    /// The watchdog tripped (no heartbeat within its timeout).
    Watchdog,
}

/// Why a request was refused.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum Refusal {
    /// The frame's CRC was right but its message does not parse (an unknown command
    /// from a newer host, or a bug).
    Malformed,
    /// The host speaks another protocol version.
    Protocol {
        /// The device's.
        device: u16,
    },
    /// Not while a pattern plays.
    Running,
    /// No upload under way ([`Command::Begin`] first).
    NoUpload,
    /// An upload larger than the device takes.
    TooLarge {
        /// The largest (bytes).
        max: u32,
    },
    /// A chunk not where the upload is, or past its end.
    BadChunk {
        /// Bytes received so far (where the next chunk must start).
        expected: u32,
    },
    /// A chunk of more than [`MAX_CHUNK`] bytes.
    ChunkTooLong {
        /// The most.
        max: u16,
    },
    /// The upload does not decode or fails the checks; what plays is untouched.
    Pattern(PatternRefusal),
    /// No pattern committed.
    NoPattern,
    /// The emergency stop is latched ([`Command::Rearm`] first).
    EmergencyStopLatched,
    /// The watchdog has tripped ([`Command::Rearm`] first).
    WatchdogTripped,
    /// No such channel.
    UnknownChannel {
        /// The channel asked for.
        channel: u8,
    },
    /// The limits would be unusable (e.g. the lowest frequency above the highest).
    BadLimits {
        /// The channel, or `None` for a device-wide setting.
        channel: Option<u8>,
        /// The value found.
        value: u64,
        /// The smallest allowed.
        min: u64,
        /// The largest allowed.
        max: u64,
    },
}

/// Why an upload was refused (the device form's [`crate::device::DecodeError`], and
/// the check against the limits).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum PatternRefusal {
    /// Fewer bytes arrived than were announced.
    Incomplete {
        /// Received.
        received: u32,
        /// Announced.
        len: u32,
    },
    /// Too short for a pattern.
    TooShort {
        /// Bytes.
        len: u32,
    },
    /// The pattern's CRC does not match.
    BadCrc {
        /// The CRC the data carries.
        saved: u32,
        /// The CRC of the bytes received.
        computed: u32,
    },
    /// Another device-form version.
    BadVersion {
        /// Found.
        found: u8,
        /// Read by the device.
        expected: u8,
    },
    /// The payload does not decode (or exceeds the device's capacity).
    Malformed,
    /// Bytes after the payload.
    TrailingBytes {
        /// How many.
        count: u32,
    },
    /// The channels' sample counts do not add up.
    SampleCountMismatch {
        /// Declared.
        declared: u32,
        /// Present.
        present: u32,
    },
    /// The pattern's structure is invalid (order, ceilings, train shape).
    InvalidPattern,
    /// The limits it carries are unusable.
    InvalidLimits,
    /// It breaks the device's limits: how many violations, and the first's channel
    /// and sample.
    BreaksLimits {
        /// Violations.
        violations: u32,
        /// The first's channel.
        channel: u32,
        /// The first's sample, if it is about one.
        sample: Option<u32>,
    },
}

impl From<crate::device::DecodeError> for PatternRefusal {
    fn from(e: crate::device::DecodeError) -> Self {
        use crate::device::DecodeError as D;
        let n = |x: usize| u32::try_from(x).unwrap_or(u32::MAX);
        match e {
            D::TooShort { len } => PatternRefusal::TooShort { len: n(len) },
            D::BadCrc { saved, computed } => PatternRefusal::BadCrc { saved, computed },
            D::BadVersion { found, expected } => PatternRefusal::BadVersion { found, expected },
            D::Malformed => PatternRefusal::Malformed,
            D::TrailingBytes { count } => PatternRefusal::TrailingBytes { count: n(count) },
            D::SampleCountMismatch { declared, present } => PatternRefusal::SampleCountMismatch {
                declared: n(declared),
                present: n(present),
            },
            D::Pattern(_) => PatternRefusal::InvalidPattern,
            D::Limits(_) => PatternRefusal::InvalidLimits,
        }
    }
}

/// A safety event on the wire: [`Event`] with its reason as its discriminant.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct WireEvent {
    /// When (µs, the pattern's clock).
    pub t_us: u64,
    /// The channel, or `None` for the device.
    pub channel: Option<u8>,
    /// [`Reason`] as `u8` (its index in [`Reason::ALL`]).
    pub reason: u8,
    /// What was asked.
    pub requested: WireRaw,
    /// What was applied.
    pub applied: WireRaw,
    /// The limit.
    pub limit: WireRaw,
}

/// [`Raw`] on the wire.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum WireRaw {
    /// [`Raw::Unsigned`].
    Unsigned(u64),
    /// [`Raw::Signed`].
    Signed(i64),
    /// [`Raw::Milli`].
    Milli(u64),
    /// [`Raw::Real`].
    Real(f64),
}

impl From<Raw> for WireRaw {
    fn from(r: Raw) -> Self {
        match r {
            Raw::Unsigned(n) => WireRaw::Unsigned(n),
            Raw::Signed(n) => WireRaw::Signed(n),
            Raw::Milli(n) => WireRaw::Milli(n),
            Raw::Real(x) => WireRaw::Real(x),
        }
    }
}

impl From<WireRaw> for Raw {
    fn from(r: WireRaw) -> Self {
        match r {
            WireRaw::Unsigned(n) => Raw::Unsigned(n),
            WireRaw::Signed(n) => Raw::Signed(n),
            WireRaw::Milli(n) => Raw::Milli(n),
            WireRaw::Real(x) => Raw::Real(x),
        }
    }
}

impl From<&Event> for WireEvent {
    fn from(e: &Event) -> Self {
        WireEvent {
            t_us: e.t_us,
            channel: e.channel,
            reason: e.reason as u8,
            requested: e.requested_raw.into(),
            applied: e.applied_raw.into(),
            limit: e.limit_raw.into(),
        }
    }
}

impl WireEvent {
    /// The event, or `None` for a reason this code does not know.
    pub fn to_event(&self) -> Option<Event> {
        Some(Event {
            t_us: self.t_us,
            channel: self.channel,
            reason: *Reason::ALL.get(usize::from(self.reason))?,
            requested_raw: self.requested.into(),
            applied_raw: self.applied.into(),
            limit_raw: self.limit.into(),
        })
    }
}

/// The frame of the emergency stop ([`ESTOP_SEQ`]): always these bytes, so a receive
/// interrupt can recognise it byte by byte ([`EstopMatcher`]) before any parsing.
pub fn estop_frame() -> ([u8; 16], usize) {
    let mut out = [0u8; 16];
    let n = frame::encode(
        &Request {
            seq: ESTOP_SEQ,
            command: Command::EmergencyStop,
        },
        &mut out,
    )
    .unwrap_or(0);
    (out, n)
}

/// Recognises [`estop_frame`] in a byte stream, one byte at a time (a handful of
/// instructions per byte: a receive interrupt can run it), right after a delimiter.
#[derive(Debug, Clone, Copy)]
pub struct EstopMatcher {
    frame: [u8; 16],
    len: usize,
    /// Bytes of the frame matched so far; `None` inside another frame.
    at: Option<usize>,
}

impl Default for EstopMatcher {
    fn default() -> Self {
        Self::new()
    }
}

impl EstopMatcher {
    /// Waiting for a frame's start.
    pub fn new() -> Self {
        let (frame, len) = estop_frame();
        EstopMatcher {
            frame,
            len,
            at: Some(0),
        }
    }

    /// Takes one byte; true when it completes the emergency stop's frame.
    #[inline]
    pub fn push(&mut self, b: u8) -> bool {
        let hit = match self.at {
            Some(k) if self.frame.get(k) == Some(&b) => {
                if k + 1 == self.len {
                    self.at = Some(0);
                    return true;
                }
                Some(k + 1)
            }
            _ => None,
        };
        // A delimiter (not part of a match) starts a new frame.
        self.at = if b == 0 && hit.is_none() {
            Some(0)
        } else {
            hit
        };
        false
    }
}

#[cfg(test)]
mod tests;
