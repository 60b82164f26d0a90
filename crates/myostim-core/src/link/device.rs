//! The stimulator's side of the link: [`LinkDevice`].
//!
//! Each [`LinkDevice::step`] is one tick of [`TICK_US`], with bounded work:
//!
//! 1. **Receive**: at most [`RX_BYTES_PER_TICK`] bytes go into the frame decoder,
//!    stopping at a complete frame (later bytes wait in the caller's receive buffer).
//! 2. **Handle** the complete frame, if any: at once for an urgent command (emergency
//!    stop, stop, heartbeat, status), otherwise only in a tick in which no pulse is due
//!    (the frame waits; nothing else is received meanwhile).
//! 3. **Play** the tick, if a run is on: the core's [`Player`] (pattern player,
//!    scheduler, safety supervisor) on the committed pattern; every pulse it lets out
//!    goes to the output stage and into the telemetry queue, every event too.
//! 4. **Transmit**: the pending answer, then telemetry, one frame per tick in which a
//!    pulse was emitted and up to [`TX_FRAMES_PER_TICK`] otherwise, each only if the
//!    transmit buffer has room for a whole frame (the tick never waits for the line).
//!
//! Patterns are double-buffered: an upload goes, chunk by chunk, into the buffer that
//! does not play, decoded as it arrives ([`StreamDecoder`]); it is checked whole at
//! [`Command::Commit`], which is refused while a pattern plays; only a commit that
//! passes every check makes it the pattern [`Command::Start`] plays. A failed,
//! interrupted or abandoned upload never touches the committed pattern.

use heapless::Deque;

use crate::device::{DevicePattern, FeedError, FinishError, StreamDecoder, MAX_SAMPLES};
use crate::pattern::{Pattern, Sample};
use crate::safety::{check_pattern, Event, Limits, MAX_CHANNELS};
use crate::stim::BiphasicPulse;
use crate::stimulator::{ChannelSamples, PlayError, Player};
use crate::units::Micros;

use super::frame::{self, Fed, FrameDecoder, MAX_FRAME, MAX_PAYLOAD};
use super::{
    Command, DeviceLimits, EndReason, Info, PatternRefusal, Refusal, Reply, Report, Request, State,
    Status, WireEvent, MAX_CHUNK, MAX_UPLOAD, PROTOCOL_VERSION,
};

/// The device's tick (µs).
pub const TICK_US: u32 = 1000;
/// The most bytes taken from the receive buffer per tick.
pub const RX_BYTES_PER_TICK: usize = 48;
/// The most frames written per tick without a pulse.
pub const TX_FRAMES_PER_TICK: usize = 3;
/// Telemetry records the device queues (pulses and events not yet sent).
pub const TELEMETRY_QUEUE: usize = 24;

/// Where the device's frames go: a transmit buffer drained by the UART (interrupt or
/// DMA), never waited for.
pub trait TxSink {
    /// Bytes the buffer can take now.
    fn free(&self) -> usize;
    /// Appends `bytes` (at most [`TxSink::free`]).
    fn write(&mut self, bytes: &[u8]);
}

/// The output stage.
pub trait Outputs {
    /// Delivers one pulse, as the supervisor let it out.
    fn deliver(&mut self, pulse: &BiphasicPulse);
    /// Drives every output to zero (a run ended: stop, emergency stop, watchdog, end).
    fn zero(&mut self, why: EndReason);
}

/// One queued telemetry record.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Telemetry {
    Pulse(BiphasicPulse),
    Event(Event),
    Ended {
        t_us: u64,
        why: EndReason,
        emitted: u64,
    },
}

/// The committed pattern's samples, channel by channel (ranges in the buffer).
struct Slot<'p> {
    samples: &'p [Sample<f32>],
    ranges: &'p [(u16, u16); MAX_CHANNELS],
}

impl ChannelSamples<f32> for Slot<'_> {
    #[inline]
    fn samples(&self, channel: usize) -> &[Sample<f32>] {
        match self.ranges.get(channel) {
            Some(&(a, b)) => self
                .samples
                .get(usize::from(a)..usize::from(b))
                .unwrap_or(&[]),
            None => &[],
        }
    }
}

/// The stimulator's side of the link (see the module docs). About 25 KiB: keep it in
/// static memory on an MCU ([`LinkDevice::new`] is `const`).
#[derive(Debug)]
pub struct LinkDevice {
    firmware: [u8; 3],
    device_limits: Limits,
    limits: Limits,
    slots: [DevicePattern; 2],
    /// The slot holding the committed pattern.
    committed: Option<usize>,
    ranges: [(u16, u16); MAX_CHANNELS],
    upload: StreamDecoder,
    uploading: bool,
    player: Option<Player<f32>>,
    state: State,
    now_us: u64,
    run_start_us: u64,
    /// The device's clock when the last run ended.
    run_end_us: Option<u64>,
    rx: FrameDecoder,
    /// The last request handled and its answer (a retransmission gets it again).
    last: Option<(u16, Report)>,
    answer: Option<Report>,
    telemetry: Deque<Telemetry, TELEMETRY_QUEUE>,
    sent: u32,
    lost: u32,
    lost_unreported: u32,
    frames: u32,
    dropped: u32,
}

impl LinkDevice {
    /// A device with built-in limits `limits` (checked: unusable limits are refused)
    /// and firmware version `firmware`.
    pub fn new(firmware: [u8; 3], limits: Limits) -> Result<Self, crate::safety::LimitError> {
        limits.check()?;
        Ok(LinkDevice {
            firmware,
            device_limits: limits,
            limits,
            slots: [DevicePattern::new(), DevicePattern::new()],
            committed: None,
            ranges: [(0, 0); MAX_CHANNELS],
            upload: StreamDecoder::new(0),
            uploading: false,
            player: None,
            state: State::Empty,
            now_us: 0,
            run_start_us: 0,
            run_end_us: None,
            rx: FrameDecoder::new(),
            last: None,
            answer: None,
            telemetry: Deque::new(),
            sent: 0,
            lost: 0,
            lost_unreported: 0,
            frames: 0,
            dropped: 0,
        })
    }

    /// Where the device is.
    pub fn state(&self) -> State {
        self.state
    }

    /// The device's clock (µs).
    pub fn now_us(&self) -> u64 {
        self.now_us
    }

    /// The device's built-in limits.
    pub fn device_limits(&self) -> &Limits {
        &self.device_limits
    }

    /// The limits in force: the built-in ones tightened by the host.
    pub fn limits(&self) -> &Limits {
        &self.limits
    }

    /// The committed pattern, if any.
    pub fn committed(&self) -> Option<&DevicePattern> {
        self.committed.and_then(|i| self.slots.get(i))
    }

    /// The playing (or last) run's player.
    pub fn player(&self) -> Option<&Player<f32>> {
        self.player.as_ref()
    }

    /// The state and counters, as [`Command::Status`] reports them.
    pub fn status(&self) -> Status {
        Status {
            state: self.state,
            now_us: self.now_us,
            run_us: self.run_us(),
            emitted: self
                .player
                .as_ref()
                .map_or(0, |p| p.supervisor_ref().emitted()),
            telemetry: self.sent,
            lost: self.lost,
            frames: self.frames,
            dropped: self.dropped,
            upload_received: if self.uploading {
                self.upload.received()
            } else {
                0
            },
        }
    }

    /// The run's clock: now while a run is on, its end once it ended.
    fn run_us(&self) -> u64 {
        let now = match (self.state, self.run_end_us) {
            (State::Running, _) | (_, None) => self.now_us,
            (_, Some(end)) => end,
        };
        now.saturating_sub(self.run_start_us)
    }

    /// The emergency stop, now (a receive interrupt that recognised the emergency
    /// stop's frame, [`super::EstopMatcher`], or a button): what
    /// [`Command::EmergencyStop`] does, without an answer (the frame itself, parsed
    /// later, is answered).
    pub fn emergency_stop(&mut self, out: &mut impl Outputs) {
        if self.state == State::Running {
            let t = self.run_us();
            if let Some(p) = self.player.as_mut() {
                let q = &mut self.telemetry;
                let lost = &mut self.lost_unreported;
                p.supervisor().emergency_stop(t, &mut |e: &Event| {
                    if q.push_back(Telemetry::Event(*e)).is_err() {
                        *lost += 1;
                    }
                });
            }
            self.end_run(EndReason::EmergencyStop, out);
        }
        self.state = State::EmergencyStopped;
    }

    fn queue(&mut self, t: Telemetry) {
        if self.telemetry.push_back(t).is_err() {
            self.lost_unreported = self.lost_unreported.saturating_add(1);
        }
    }

    fn end_run(&mut self, why: EndReason, out: &mut impl Outputs) {
        out.zero(why);
        let emitted = self
            .player
            .as_ref()
            .map_or(0, |p| p.supervisor_ref().emitted());
        let t_us = self.run_us();
        self.run_end_us = Some(self.now_us);
        self.queue(Telemetry::Ended { t_us, why, emitted });
        self.state = match why {
            EndReason::EmergencyStop => State::EmergencyStopped,
            EndReason::Watchdog => State::WatchdogTripped,
            EndReason::Finished | EndReason::Stopped => {
                if self.committed.is_some() {
                    State::Ready
                } else {
                    State::Empty
                }
            }
        };
    }

    /// One tick (see the module docs): `rx` gives the received bytes (`None`: no more
    /// now), `tx` takes the frames, `out` is the output stage.
    pub fn step(
        &mut self,
        rx: &mut impl FnMut() -> Option<u8>,
        tx: &mut impl TxSink,
        out: &mut impl Outputs,
    ) {
        // 1. Receive.
        if !self.rx.is_ready() {
            for _ in 0..RX_BYTES_PER_TICK {
                let Some(b) = rx() else { break };
                match self.rx.push(b) {
                    Fed::Pending => {}
                    Fed::Frame => {
                        self.frames = self.frames.wrapping_add(1);
                        break;
                    }
                    Fed::Dropped(_) => self.dropped = self.dropped.wrapping_add(1),
                }
            }
        }
        // 2. Handle.
        let due = self.state == State::Running
            && self.player.as_ref().is_some_and(|p| {
                p.next_pulse_us()
                    .is_some_and(|t| t < self.run_us() + u64::from(TICK_US))
            });
        if self.rx.is_ready() {
            self.handle_frame(due, out);
        }
        // 3. Play.
        let mut pulses = 0u32;
        if self.state == State::Running {
            pulses = self.play(out);
        }
        // 4. Transmit.
        let frames = if pulses > 0 { 1 } else { TX_FRAMES_PER_TICK };
        for _ in 0..frames {
            if !self.transmit_one(tx) {
                break;
            }
        }
        self.now_us += u64::from(TICK_US);
    }

    fn play(&mut self, out: &mut impl Outputs) -> u32 {
        let t = self.run_us();
        let (Some(p), Some(i)) = (self.player.as_mut(), self.committed) else {
            return 0;
        };
        let Some(dp) = self.slots.get(i) else {
            return 0;
        };
        let slot = Slot {
            samples: &dp.samples,
            ranges: &self.ranges,
        };
        let sink = core::cell::RefCell::new((&mut self.telemetry, &mut self.lost_unreported));
        let push = |t: Telemetry| {
            let mut g = sink.borrow_mut();
            let (q, lost) = &mut *g;
            if q.push_back(t).is_err() {
                **lost = lost.saturating_add(1);
            }
        };
        let mut n = 0u32;
        let enabled = p.tick(
            &slot,
            t,
            TICK_US,
            &mut |pulse: &BiphasicPulse| {
                out.deliver(pulse);
                n += 1;
                push(Telemetry::Pulse(*pulse));
            },
            &mut |e: &Event| push(Telemetry::Event(*e)),
        );
        let end = p.end().0;
        if !enabled {
            let why = if p.supervisor_ref().emergency_stopped() {
                EndReason::EmergencyStop
            } else {
                EndReason::Watchdog
            };
            self.end_run(why, out);
        } else if t + u64::from(TICK_US) >= end {
            self.end_run(EndReason::Finished, out);
        }
        n
    }

    /// Writes one frame if there is one and room for it; false otherwise.
    fn transmit_one(&mut self, tx: &mut impl TxSink) -> bool {
        if tx.free() < MAX_FRAME {
            return false;
        }
        let report = if let Some(a) = self.answer.take() {
            a
        } else if self.lost_unreported > 0 {
            let count = self.lost_unreported;
            self.lost_unreported = 0;
            self.lost = self.lost.saturating_add(count);
            self.sent = self.sent.wrapping_add(count);
            Report::Lost {
                n: self.sent,
                count,
            }
        } else if let Some(t) = self.telemetry.pop_front() {
            let n = self.sent;
            self.sent = self.sent.wrapping_add(1);
            match t {
                Telemetry::Pulse(pulse) => Report::Pulse { n, pulse },
                Telemetry::Event(e) => Report::Event {
                    n,
                    event: WireEvent::from(&e),
                },
                Telemetry::Ended { t_us, why, emitted } => Report::Ended {
                    n,
                    t_us,
                    why,
                    emitted,
                },
            }
        } else {
            return false;
        };
        let mut buf = [0u8; MAX_FRAME];
        if let Ok(n) = frame::encode(&report, &mut buf) {
            if let Some(b) = buf.get(..n) {
                tx.write(b);
            }
        }
        true
    }

    fn handle_frame(&mut self, pulse_due: bool, out: &mut impl Outputs) {
        let mut copy = [0u8; MAX_PAYLOAD];
        let payload = match self.rx.payload() {
            Some(p) => match copy.get_mut(..p.len()) {
                Some(c) => {
                    c.copy_from_slice(p);
                    &*c
                }
                None => return,
            },
            None => return,
        };
        let req = match postcard::from_bytes::<Request<'_>>(payload) {
            Ok(r) => r,
            Err(_) => {
                // The CRC was right: answer with the number, if it can be read.
                if let Ok((seq, _)) = postcard::take_from_bytes::<u16>(payload) {
                    self.answer = Some(Report::Refused {
                        seq,
                        reason: Refusal::Malformed,
                    });
                }
                self.rx.clear();
                return;
            }
        };
        if pulse_due && !req.command.is_urgent() {
            return; // handled in a tick without a pulse
        }
        // A retransmission of the last request: the same answer, not done again (the
        // emergency stop is always done).
        let report = match self.last {
            Some((seq, report)) if seq == req.seq && req.command != Command::EmergencyStop => {
                report
            }
            _ => {
                let seq = req.seq;
                let result = self.execute(req.command, out);
                let report = match result {
                    Ok(reply) => Report::Ack { seq, reply },
                    Err(reason) => Report::Refused { seq, reason },
                };
                self.last = Some((seq, report));
                report
            }
        };
        self.rx.clear();
        self.answer = Some(report);
    }

    fn execute(&mut self, cmd: Command<'_>, out: &mut impl Outputs) -> Result<Reply, Refusal> {
        let running = self.state == State::Running;
        match cmd {
            Command::Hello { protocol } => {
                if protocol != PROTOCOL_VERSION {
                    return Err(Refusal::Protocol {
                        device: PROTOCOL_VERSION,
                    });
                }
                Ok(Reply::Info(Info {
                    protocol: PROTOCOL_VERSION,
                    firmware: self.firmware,
                    channels: MAX_CHANNELS as u8,
                    max_samples: MAX_SAMPLES as u16,
                    max_chunk: MAX_CHUNK as u16,
                    max_upload: MAX_UPLOAD,
                    tick_us: TICK_US,
                }))
            }
            Command::GetChannelLimits { channel } => {
                match self.limits.channels.get(usize::from(channel)) {
                    Some(l) => Ok(Reply::ChannelLimits {
                        channel,
                        limits: *l,
                    }),
                    None => Err(Refusal::UnknownChannel { channel }),
                }
            }
            Command::GetDeviceLimits => Ok(Reply::DeviceLimits(device_part(&self.limits))),
            Command::Status => Ok(Reply::Status(self.status())),
            Command::Begin { len } => {
                if len > MAX_UPLOAD {
                    return Err(Refusal::TooLarge { max: MAX_UPLOAD });
                }
                let i = self.upload_slot();
                if let Some(dst) = self.slots.get_mut(i) {
                    self.upload.restart(len, dst);
                }
                self.uploading = true;
                Ok(Reply::Received { received: 0 })
            }
            Command::Chunk {
                offset,
                data: chunk,
            } => {
                if !self.uploading {
                    return Err(Refusal::NoUpload);
                }
                if chunk.len() > MAX_CHUNK {
                    return Err(Refusal::ChunkTooLong {
                        max: MAX_CHUNK as u16,
                    });
                }
                let i = self.upload_slot();
                let dst = self.slots.get_mut(i).ok_or(Refusal::NoUpload)?;
                self.upload.feed(offset, chunk, dst).map_err(|e| match e {
                    FeedError::BadOffset { expected } => Refusal::BadChunk { expected },
                    FeedError::PastEnd { .. } => Refusal::BadChunk {
                        expected: self.upload.received(),
                    },
                })?;
                Ok(Reply::Received {
                    received: self.upload.received(),
                })
            }
            Command::Commit => {
                if running {
                    return Err(Refusal::Running);
                }
                if !self.uploading {
                    return Err(Refusal::NoUpload);
                }
                self.uploading = false;
                let i = self.upload_slot();
                let limits = self.limits;
                let dst = self.slots.get_mut(i).ok_or(Refusal::NoUpload)?;
                self.upload.finish(dst).map_err(|e| {
                    Refusal::Pattern(match e {
                        FinishError::Incomplete { received, len } => {
                            PatternRefusal::Incomplete { received, len }
                        }
                        FinishError::Decode(d) => PatternRefusal::from(d),
                    })
                })?;
                let effective = match &dst.limits {
                    Some(embedded) => limits.tighten(embedded),
                    None => limits,
                };
                if let Err(r) = check_against(dst, &effective) {
                    *dst = DevicePattern::new();
                    return Err(r);
                }
                // Passed: it becomes the committed pattern.
                let mut ranges = [(0u16, 0u16); MAX_CHANNELS];
                let mut at = 0u16;
                for (r, c) in ranges.iter_mut().zip(dst.channels.iter()) {
                    *r = (at, at.saturating_add(c.sample_count));
                    at = r.1;
                }
                let reply = Reply::Committed {
                    channels: dst.channels.len() as u8,
                    samples: dst.samples.len() as u16,
                    end_us: dst.end.0,
                };
                self.ranges = ranges;
                self.committed = Some(i);
                self.player = None;
                if matches!(self.state, State::Empty) {
                    self.state = State::Ready;
                }
                Ok(reply)
            }
            Command::Start => {
                match self.state {
                    State::Running => return Err(Refusal::Running),
                    State::EmergencyStopped => return Err(Refusal::EmergencyStopLatched),
                    State::WatchdogTripped => return Err(Refusal::WatchdogTripped),
                    State::Empty => return Err(Refusal::NoPattern),
                    State::Ready => {}
                }
                let dp = self
                    .committed
                    .and_then(|i| self.slots.get(i))
                    .ok_or(Refusal::NoPattern)?;
                let effective = match &dp.limits {
                    Some(embedded) => self.limits.tighten(embedded),
                    None => self.limits,
                };
                let channels = dp.core_channels();
                let pattern = Pattern {
                    channels: &channels,
                    end: dp.end,
                };
                // Built in place in its `Option` (a few KiB: not moved through the stack
                // more than once).
                self.player = None;
                let player = Player::new(&pattern, effective).map_err(play_refusal)?;
                self.player = Some(player);
                self.run_start_us = self.now_us;
                self.run_end_us = None;
                self.state = State::Running;
                Ok(Reply::Started { n: self.sent })
            }
            Command::Stop => {
                if running {
                    self.end_run(EndReason::Stopped, out);
                }
                Ok(Reply::Done)
            }
            Command::EmergencyStop => {
                self.emergency_stop(out);
                Ok(Reply::Done)
            }
            Command::Rearm => {
                if matches!(self.state, State::EmergencyStopped | State::WatchdogTripped) {
                    self.state = if self.committed.is_some() {
                        State::Ready
                    } else {
                        State::Empty
                    };
                }
                Ok(Reply::Done)
            }
            Command::Heartbeat => {
                let t = self.run_us();
                if running {
                    if let Some(p) = self.player.as_mut() {
                        p.supervisor().feed(t);
                    }
                }
                Ok(Reply::Done)
            }
            Command::TightenChannel { channel, limits } => {
                if running {
                    return Err(Refusal::Running);
                }
                let mut other = self.limits;
                *other
                    .channels
                    .get_mut(usize::from(channel))
                    .ok_or(Refusal::UnknownChannel { channel })? = limits;
                self.apply_tightened(other)
            }
            Command::TightenDevice { limits } => {
                if running {
                    return Err(Refusal::Running);
                }
                let mut other = self.limits;
                other.channel_count = limits.channel_count;
                other.watchdog_timeout_us = limits.watchdog_timeout_us;
                other.min_channel_gap_us = limits.min_channel_gap_us;
                other.max_schedule_delay_us = limits.max_schedule_delay_us;
                self.apply_tightened(other)
            }
        }
    }

    fn apply_tightened(&mut self, other: Limits) -> Result<Reply, Refusal> {
        let t = self.limits.tighten(&other);
        t.check().map_err(|e| Refusal::BadLimits {
            channel: e.channel,
            value: e.value,
            min: e.min,
            max: e.max,
        })?;
        self.limits = t;
        Ok(Reply::Done)
    }

    /// The slot an upload goes to: the one that does not hold the committed pattern.
    fn upload_slot(&self) -> usize {
        match self.committed {
            Some(0) => 1,
            _ => 0,
        }
    }
}

fn device_part(l: &Limits) -> DeviceLimits {
    DeviceLimits {
        channel_count: l.channel_count,
        watchdog_timeout_us: l.watchdog_timeout_us,
        min_channel_gap_us: l.min_channel_gap_us,
        max_schedule_delay_us: l.max_schedule_delay_us,
    }
}

fn play_refusal(e: PlayError) -> Refusal {
    match e {
        PlayError::Limits(e) => Refusal::BadLimits {
            channel: e.channel,
            value: e.value,
            min: e.min,
            max: e.max,
        },
        PlayError::Pattern { first, count } => Refusal::Pattern(PatternRefusal::BreaksLimits {
            violations: u32::try_from(count).unwrap_or(u32::MAX),
            channel: u32::try_from(first.channel).unwrap_or(u32::MAX),
            sample: first.sample.map(|s| u32::try_from(s).unwrap_or(u32::MAX)),
        }),
    }
}

/// The committed pattern checked against the limits it will play within.
fn check_against(dp: &DevicePattern, limits: &Limits) -> Result<(), Refusal> {
    let channels = dp.core_channels();
    let pattern = Pattern {
        channels: &channels,
        end: Micros(dp.end.0),
    };
    let mut first = None;
    let count = check_pattern(&pattern, limits, |v| {
        if first.is_none() {
            first = Some(v);
        }
    });
    match first {
        None => Ok(()),
        Some(first) => Err(play_refusal(PlayError::Pattern { first, count })),
    }
}
