//! The serial transport and the request/answer client.

use std::collections::VecDeque;
use std::io::{Read, Write};
use std::time::{Duration, Instant};

use myostim_core::link::frame::{self, Fed, FrameDecoder, MAX_FRAME};
use myostim_core::link::{
    estop_frame, Command, Info, Refusal, Reply, Report, Request, ESTOP_SEQ, PROTOCOL_VERSION,
};

/// A byte stream to a device: a serial port, or anything that reads and writes.
pub trait Port: Read + Write + Send {}
impl<T: Read + Write + Send> Port for T {}

/// Opens a serial port (raw, 115,200 baud, 8N1; a pty ignores the rate) with a short
/// read timeout, as the [`Client`] polls it.
pub fn open_port(path: &str) -> Result<Box<dyn Port>, LinkError> {
    let p = serialport::new(path, 115_200)
        .timeout(Duration::from_millis(2))
        .open_native()
        .map_err(|e| LinkError::Io(format!("cannot open {path}: {e}")))?;
    Ok(Box::new(p))
}

/// Why a request did not succeed.
#[derive(Debug, Clone, PartialEq)]
pub enum LinkError {
    /// The device refused it; nothing changed on the device.
    Refused {
        /// The command, as sent.
        command: String,
        /// The device's reason.
        reason: Refusal,
    },
    /// No answer after every retransmission.
    Timeout {
        /// What was waited for.
        what: String,
    },
    /// The port failed.
    Io(String),
    /// An answer of the wrong kind.
    Unexpected(String),
    /// A pattern too large to announce.
    TooLarge {
        /// Its length (bytes).
        len: usize,
    },
}

impl std::fmt::Display for LinkError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            LinkError::Refused { command, reason } => {
                write!(f, "{command} refused: {}", describe(reason))
            }
            LinkError::Timeout { what } => write!(f, "no answer ({what}) after every retry"),
            LinkError::Io(m) => write!(f, "{m}"),
            LinkError::Unexpected(m) => write!(f, "unexpected answer {m}"),
            LinkError::TooLarge { len } => write!(f, "a pattern of {len} bytes is too large"),
        }
    }
}

impl std::error::Error for LinkError {}

/// A refusal in words.
pub fn describe(r: &Refusal) -> String {
    use myostim_core::link::PatternRefusal as P;
    match r {
        Refusal::Malformed => "the device could not parse the request".into(),
        Refusal::Protocol { device } => {
            format!("the device speaks protocol {device}, this host {PROTOCOL_VERSION}")
        }
        Refusal::Running => "not while a pattern plays".into(),
        Refusal::NoUpload => "no upload under way".into(),
        Refusal::TooLarge { max } => format!("the device takes at most {max} bytes"),
        Refusal::BadChunk { expected } => format!("the next chunk must start at byte {expected}"),
        Refusal::ChunkTooLong { max } => format!("a chunk holds at most {max} bytes"),
        Refusal::NoPattern => "no pattern committed".into(),
        Refusal::EmergencyStopLatched => "the emergency stop is latched (re-arm first)".into(),
        Refusal::WatchdogTripped => "the watchdog has tripped (re-arm first)".into(),
        Refusal::UnknownChannel { channel } => format!("no channel {channel}"),
        Refusal::BadLimits {
            channel,
            value,
            min,
            max,
        } => format!(
            "{}: the limits would be unusable ({value} outside [{min}, {max}])",
            channel.map_or("device".to_string(), |c| format!("channel {c}"))
        ),
        Refusal::Pattern(p) => match p {
            P::Incomplete { received, len } => {
                format!("pattern incomplete: {received} of {len} bytes received")
            }
            P::TooShort { len } => format!("pattern of {len} bytes: too short"),
            P::BadCrc { saved, computed } => format!(
                "pattern refused: bad CRC (the data says {saved:#010x}, the bytes give {computed:#010x})"
            ),
            P::BadVersion { found, expected } => {
                format!("pattern version {found}: the device reads version {expected}")
            }
            P::Malformed => "pattern refused: malformed payload".into(),
            P::TrailingBytes { count } => format!("pattern refused: {count} bytes after the payload"),
            P::SampleCountMismatch { declared, present } => format!(
                "pattern refused: the channels declare {declared} samples, {present} are present"
            ),
            P::InvalidPattern => "pattern refused: invalid structure".into(),
            P::InvalidLimits => "pattern refused: its limits are unusable".into(),
            P::BreaksLimits {
                violations,
                channel,
                sample,
            } => format!(
                "pattern breaks the device's limits ({violations} violations; first: channel {channel}{})",
                sample.map_or(String::new(), |s| format!(", sample {s}"))
            ),
        },
    }
}

/// Counters of a client's traffic.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ClientStats {
    /// Requests sent (retransmissions included).
    pub sent: u64,
    /// Retransmissions.
    pub retransmitted: u64,
    /// Frames received and parsed.
    pub received: u64,
    /// Frames dropped (bad CRC, COBS, unparseable).
    pub dropped: u64,
}

/// Requests and answers over a [`Port`].
pub struct Client {
    port: Box<dyn Port>,
    seq: u16,
    decoder: FrameDecoder,
    /// Reports that are not the awaited answer (telemetry, late answers).
    reports: VecDeque<Report>,
    /// How long to wait for an answer before sending again.
    pub timeout: Duration,
    /// How many times to send a request before giving up.
    pub attempts: u32,
    /// Traffic counters.
    pub stats: ClientStats,
}

impl std::fmt::Debug for Client {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Client")
            .field("seq", &self.seq)
            .field("stats", &self.stats)
            .finish()
    }
}

impl Client {
    /// A client on `port`: answers awaited 200 ms, each request sent up to 10 times.
    pub fn new(port: Box<dyn Port>) -> Self {
        Client {
            port,
            seq: 0,
            decoder: FrameDecoder::new(),
            reports: VecDeque::new(),
            timeout: Duration::from_millis(200),
            attempts: 10,
            stats: ClientStats::default(),
        }
    }

    fn send_bytes(&mut self, bytes: &[u8]) -> Result<(), LinkError> {
        // A delimiter first: whatever the device had of a broken frame is dropped.
        let mut b = Vec::with_capacity(bytes.len() + 1);
        b.push(0);
        b.extend_from_slice(bytes);
        self.port
            .write_all(&b)
            .and_then(|()| self.port.flush())
            .map_err(|e| LinkError::Io(format!("cannot write: {e}")))?;
        self.stats.sent += 1;
        Ok(())
    }

    /// Reads what has arrived, waiting at most `wait` for the first bytes; complete
    /// reports are queued ([`Client::take_reports`]).
    pub fn poll(&mut self, wait: Duration) -> Result<(), LinkError> {
        let until = Instant::now() + wait;
        let mut buf = [0u8; 512];
        loop {
            match self.port.read(&mut buf) {
                Ok(0) => {}
                Ok(n) => {
                    for &b in &buf[..n] {
                        self.push(b);
                    }
                    continue;
                }
                Err(e)
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::TimedOut
                            | std::io::ErrorKind::WouldBlock
                            | std::io::ErrorKind::Interrupted
                    ) => {}
                Err(e) => return Err(LinkError::Io(format!("cannot read: {e}"))),
            }
            if Instant::now() >= until {
                return Ok(());
            }
        }
    }

    fn push(&mut self, b: u8) {
        match self.decoder.push(b) {
            Fed::Frame => {
                let parsed = self.decoder.payload().and_then(frame::parse::<Report>);
                self.decoder.clear();
                match parsed {
                    Some(r) => {
                        self.stats.received += 1;
                        self.reports.push_back(r);
                    }
                    None => self.stats.dropped += 1,
                }
            }
            Fed::Dropped(_) => self.stats.dropped += 1,
            Fed::Pending => {}
        }
    }

    /// The reports received so far that were not answers awaited.
    pub fn take_reports(&mut self) -> Vec<Report> {
        self.reports.drain(..).collect()
    }

    fn take_answer(&mut self, seq: u16) -> Option<Result<Reply, Refusal>> {
        let i = self.reports.iter().position(|r| {
            matches!(r, Report::Ack { seq: s, .. } | Report::Refused { seq: s, .. } if *s == seq)
        })?;
        match self.reports.remove(i)? {
            Report::Ack { reply, .. } => Some(Ok(reply)),
            Report::Refused { reason, .. } => Some(Err(reason)),
            _ => None,
        }
    }

    /// Sends `command` and waits for its answer, sending it again (same number) after
    /// each timeout; a refusal is an error naming the reason.
    pub fn call(&mut self, command: Command<'_>) -> Result<Reply, LinkError> {
        self.seq = self.seq.wrapping_add(1).max(1);
        let seq = self.seq;
        let mut buf = [0u8; MAX_FRAME];
        let n = frame::encode(&Request { seq, command }, &mut buf)
            .map_err(|e| LinkError::Unexpected(format!("cannot frame {command:?}: {e:?}")))?;
        self.exchange(seq, &buf[..n], &format!("{command:?}"))
    }

    fn exchange(&mut self, seq: u16, frame: &[u8], what: &str) -> Result<Reply, LinkError> {
        for attempt in 0..self.attempts {
            if attempt > 0 {
                self.stats.retransmitted += 1;
            }
            self.send_bytes(frame)?;
            let until = Instant::now() + self.timeout;
            while Instant::now() < until {
                self.poll(Duration::from_millis(1))?;
                if let Some(a) = self.take_answer(seq) {
                    return a.map_err(|reason| LinkError::Refused {
                        command: short(what),
                        reason,
                    });
                }
            }
        }
        Err(LinkError::Timeout {
            what: format!("answer to {}", short(what)),
        })
    }

    /// Opens the session: [`Command::Hello`] with this host's protocol version.
    pub fn hello(&mut self) -> Result<Info, LinkError> {
        match self.call(Command::Hello {
            protocol: PROTOCOL_VERSION,
        })? {
            Reply::Info(i) => Ok(i),
            other => Err(LinkError::Unexpected(format!("{other:?}"))),
        }
    }

    /// The emergency stop (its fixed frame, number 0), sent until acknowledged;
    /// returns the time from the first send to the acknowledgement.
    pub fn emergency_stop(&mut self) -> Result<Duration, LinkError> {
        let (f, n) = estop_frame();
        // An earlier acknowledgement of number 0 is not this one's.
        self.reports
            .retain(|r| !matches!(r, Report::Ack { seq: ESTOP_SEQ, .. }));
        let t0 = Instant::now();
        self.exchange(ESTOP_SEQ, &f[..n], "EmergencyStop")?;
        Ok(t0.elapsed())
    }
}

fn short(what: &str) -> String {
    match what.find(|c: char| !c.is_alphanumeric()) {
        Some(i) => what[..i].to_string(),
        None => what.to_string(),
    }
}
