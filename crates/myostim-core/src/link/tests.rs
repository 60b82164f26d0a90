use std::collections::VecDeque;
use std::vec::Vec;

use proptest::prelude::*;

use super::frame::{self, Drop, Fed, FrameDecoder, MAX_FRAME};
use super::*;
use crate::device::{self, DevicePattern};
use crate::pattern::{Channel, Pattern, Sample, TrainShape};
use crate::safety::{ChannelLimits, Limits, Reason};
use crate::stim::Phase;
use crate::units::{Current, Frequency, Micros, PulseWidth};

fn decode_all(bytes: &[u8]) -> Vec<Vec<u8>> {
    let mut d = FrameDecoder::new();
    let mut out = Vec::new();
    for &b in bytes {
        if d.push(b) == Fed::Frame {
            out.push(d.payload().unwrap().to_vec());
            d.clear();
        }
    }
    out
}

fn frame_of<T: serde::Serialize>(m: &T) -> Vec<u8> {
    let mut buf = [0u8; MAX_FRAME];
    let n = frame::encode(m, &mut buf).unwrap();
    buf[..n].to_vec()
}

fn arb_limits() -> impl Strategy<Value = ChannelLimits> {
    (any::<[u32; 14]>(), any::<u64>()).prop_map(|(v, t)| ChannelLimits {
        max_amplitude_ua: v[0],
        max_phase_width_us: v[1],
        min_frequency_mhz: v[2],
        max_frequency_mhz: v[3],
        min_interval_us: v[4],
        train_break_us: v[5],
        ramp_break_us: v[13],
        max_train_us: t,
        max_charge_per_phase_nc: v[6],
        electrode_area_mm2: v[7],
        max_charge_density_nc_per_cm2: v[8],
        max_amplitude_step_ua: v[9],
        max_width_step_us: v[10],
        max_interphase_gap_us: v[11],
        max_on_time_per_s_us: v[12],
    })
}

fn arb_device_limits() -> impl Strategy<Value = DeviceLimits> {
    (any::<u8>(), any::<u32>(), any::<u32>(), any::<u32>()).prop_map(|(c, w, g, d)| DeviceLimits {
        channel_count: c,
        watchdog_timeout_us: w,
        min_channel_gap_us: g,
        max_schedule_delay_us: d,
    })
}

/// Every command; a chunk's data up to MAX_CHUNK bytes.
fn arb_request(
) -> impl Strategy<Value = (u16, u8, u32, u32, Vec<u8>, ChannelLimits, DeviceLimits, u8)> {
    (
        any::<u16>(),
        any::<u8>(),
        any::<u32>(),
        any::<u32>(),
        proptest::collection::vec(any::<u8>(), 0..=MAX_CHUNK),
        arb_limits(),
        arb_device_limits(),
        0u8..14,
    )
}

fn build_command<'a>(
    k: u8,
    small: u8,
    a: u32,
    b: u32,
    data: &'a [u8],
    cl: ChannelLimits,
    dl: DeviceLimits,
) -> Command<'a> {
    match k {
        0 => Command::Hello { protocol: a as u16 },
        1 => Command::GetChannelLimits { channel: small },
        2 => Command::GetDeviceLimits,
        3 => Command::Status,
        4 => Command::Begin { len: a },
        5 => Command::Chunk { offset: b, data },
        6 => Command::Commit,
        7 => Command::Start,
        8 => Command::Stop,
        9 => Command::EmergencyStop,
        10 => Command::Rearm,
        11 => Command::Heartbeat,
        12 => Command::TightenChannel {
            channel: small,
            limits: cl,
        },
        _ => Command::TightenDevice { limits: dl },
    }
}

fn arb_raw() -> impl Strategy<Value = WireRaw> {
    prop_oneof![
        any::<u64>().prop_map(WireRaw::Unsigned),
        any::<i64>().prop_map(WireRaw::Signed),
        any::<u64>().prop_map(WireRaw::Milli),
        // Any bits but NaN's (NaN != NaN): compared by bits below anyway.
        any::<f64>().prop_map(WireRaw::Real),
    ]
}

fn arb_report() -> impl Strategy<Value = Report> {
    let pulse =
        (any::<u64>(), any::<u8>(), any::<[u32; 5]>()).prop_map(|(t, c, v)| BiphasicPulse {
            t_us: t,
            channel: c,
            first: Phase {
                amplitude_ua: v[0],
                width_us: v[1],
            },
            interphase_gap_us: v[2],
            second: Phase {
                amplitude_ua: v[3],
                width_us: v[4],
            },
        });
    let event = (
        any::<u64>(),
        proptest::option::of(any::<u8>()),
        any::<u8>(),
        arb_raw(),
        arb_raw(),
        arb_raw(),
    )
        .prop_map(|(t, c, r, a, b, l)| WireEvent {
            t_us: t,
            channel: c,
            reason: r,
            requested: a,
            applied: b,
            limit: l,
        });
    let refusal = prop_oneof![
        Just(Refusal::Malformed),
        any::<u16>().prop_map(|device| Refusal::Protocol { device }),
        Just(Refusal::Running),
        Just(Refusal::NoUpload),
        any::<u32>().prop_map(|max| Refusal::TooLarge { max }),
        any::<u32>().prop_map(|expected| Refusal::BadChunk { expected }),
        any::<u16>().prop_map(|max| Refusal::ChunkTooLong { max }),
        (any::<u32>(), any::<u32>()).prop_map(|(a, b)| Refusal::Pattern(PatternRefusal::BadCrc {
            saved: a,
            computed: b
        })),
        (
            any::<u32>(),
            any::<u32>(),
            proptest::option::of(any::<u32>())
        )
            .prop_map(|(a, b, c)| {
                Refusal::Pattern(PatternRefusal::BreaksLimits {
                    violations: a,
                    channel: b,
                    sample: c,
                })
            }),
        (any::<u32>(), any::<u32>()).prop_map(|(a, b)| Refusal::Pattern(
            PatternRefusal::Incomplete {
                received: a,
                len: b
            }
        )),
        Just(Refusal::NoPattern),
        Just(Refusal::EmergencyStopLatched),
        Just(Refusal::WatchdogTripped),
        any::<u8>().prop_map(|channel| Refusal::UnknownChannel { channel }),
        (
            proptest::option::of(any::<u8>()),
            any::<u64>(),
            any::<u64>(),
            any::<u64>()
        )
            .prop_map(|(channel, value, min, max)| Refusal::BadLimits {
                channel,
                value,
                min,
                max
            }),
    ];
    let state = prop_oneof![
        Just(State::Empty),
        Just(State::Ready),
        Just(State::Running),
        Just(State::EmergencyStopped),
        Just(State::WatchdogTripped),
    ];
    let why = prop_oneof![
        Just(EndReason::Finished),
        Just(EndReason::Stopped),
        Just(EndReason::EmergencyStop),
        Just(EndReason::Watchdog),
    ];
    let status = (state, any::<[u64; 3]>(), any::<[u32; 5]>()).prop_map(|(state, a, b)| Status {
        state,
        now_us: a[0],
        run_us: a[1],
        emitted: a[2],
        telemetry: b[0],
        lost: b[1],
        frames: b[2],
        dropped: b[3],
        upload_received: b[4],
    });
    let reply = prop_oneof![
        Just(Reply::Done),
        (
            any::<u16>(),
            any::<[u8; 3]>(),
            any::<u8>(),
            any::<[u16; 2]>(),
            any::<[u32; 2]>()
        )
            .prop_map(|(p, f, c, s, u)| Reply::Info(Info {
                protocol: p,
                firmware: f,
                channels: c,
                max_samples: s[0],
                max_chunk: s[1],
                max_upload: u[0],
                tick_us: u[1],
            })),
        (any::<u8>(), arb_limits())
            .prop_map(|(channel, limits)| Reply::ChannelLimits { channel, limits }),
        arb_device_limits().prop_map(Reply::DeviceLimits),
        status.prop_map(Reply::Status),
        any::<u32>().prop_map(|received| Reply::Received { received }),
        (any::<u8>(), any::<u16>(), any::<u64>()).prop_map(|(channels, samples, end_us)| {
            Reply::Committed {
                channels,
                samples,
                end_us,
            }
        }),
        any::<u32>().prop_map(|n| Reply::Started { n }),
    ];
    prop_oneof![
        (any::<u16>(), reply).prop_map(|(seq, reply)| Report::Ack { seq, reply }),
        (any::<u16>(), refusal).prop_map(|(seq, reason)| Report::Refused { seq, reason }),
        (any::<u32>(), pulse).prop_map(|(n, pulse)| Report::Pulse { n, pulse }),
        (any::<u32>(), event).prop_map(|(n, event)| Report::Event { n, event }),
        (any::<u32>(), any::<u64>(), why, any::<u64>()).prop_map(|(n, t_us, why, emitted)| {
            Report::Ended {
                n,
                t_us,
                why,
                emitted,
            }
        }),
        (any::<u32>(), any::<u32>()).prop_map(|(n, count)| Report::Lost { n, count }),
    ]
}

/// Bit-exact comparison (a NaN in an event's value equals itself).
fn same(a: &Report, b: &Report) -> bool {
    format!("{a:?}") == format!("{b:?}")
        && match (a, b) {
            (Report::Event { event: x, .. }, Report::Event { event: y, .. }) => {
                let bits = |r: &WireRaw| match r {
                    WireRaw::Real(v) => v.to_bits(),
                    WireRaw::Unsigned(n) | WireRaw::Milli(n) => *n,
                    WireRaw::Signed(n) => *n as u64,
                };
                [x.requested, x.applied, x.limit]
                    .iter()
                    .zip([y.requested, y.applied, y.limit].iter())
                    .all(|(p, q)| bits(p) == bits(q))
            }
            _ => true,
        }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    /// Every request: framed, unframed, parsed back equal; the frame has one zero
    /// byte (its delimiter, at its end) and fits MAX_FRAME.
    #[test]
    fn every_request_round_trips((seq, small, a, b, data, cl, dl, k) in arb_request()) {
        let req = Request { seq, command: build_command(k, small, a, b, &data, cl, dl) };
        let f = frame_of(&req);
        prop_assert!(f.len() <= MAX_FRAME);
        prop_assert_eq!(f.iter().filter(|&&x| x == 0).count(), 1);
        prop_assert_eq!(*f.last().unwrap(), 0);
        let got = decode_all(&f);
        prop_assert_eq!(got.len(), 1);
        let back: Request<'_> = postcard::from_bytes(&got[0]).unwrap();
        prop_assert_eq!(back, req);
    }

    /// Every report, the same way.
    #[test]
    fn every_report_round_trips(r in arb_report()) {
        let f = frame_of(&r);
        prop_assert!(f.len() <= MAX_FRAME);
        let got = decode_all(&f);
        prop_assert_eq!(got.len(), 1);
        let back: Report = postcard::from_bytes(&got[0]).unwrap();
        prop_assert!(same(&back, &r), "{:?} != {:?}", back, r);
    }

    /// Any single corrupted byte of a frame (or a lost one) never yields a different
    /// message: the frame is dropped, or (a byte changed into a delimiter) dropped
    /// with the rest resynchronised, and the next frame is received intact.
    #[test]
    fn a_corrupted_frame_is_dropped_and_the_next_one_received(
        (seq, small, a, b, data, cl, dl, k) in arb_request(),
        at in any::<prop::sample::Index>(),
        v in any::<u8>(),
        lose in any::<bool>(),
    ) {
        let req = Request { seq, command: build_command(k, small, a, b, &data, cl, dl) };
        let f = frame_of(&req);
        let i = at.index(f.len() - 1); // not the delimiter
        let mut bad = f.clone();
        if lose { bad.remove(i); } else { prop_assume!(bad[i] != v); bad[i] = v; }
        let next = frame_of(&Request { seq: 7, command: Command::Heartbeat });
        let mut stream = bad.clone();
        stream.extend_from_slice(&next);
        let got = decode_all(&stream);
        for g in &got {
            let m: Result<Request<'_>, _> = postcard::from_bytes(g);
            prop_assert!(m.as_ref().is_ok_and(|m| *m == Request { seq: 7, command: Command::Heartbeat }),
                "a corrupted frame was received as {:?}", m);
        }
        prop_assert_eq!(got.len(), 1);
    }
}

#[test]
fn frame_decoder_names_why_it_drops() {
    let mut d = FrameDecoder::new();
    // Too short: 3 bytes.
    let mut buf = [0u8; 16];
    let n = cobs::try_encode(&[1, 2, 3], &mut buf).unwrap();
    let mut last = Fed::Pending;
    for &b in buf[..n].iter().chain(&[0]) {
        last = d.push(b);
    }
    assert_eq!(last, Fed::Dropped(Drop::TooShort));
    // Bad CRC.
    let n = cobs::try_encode(&[1, 2, 3, 4, 5, 6], &mut buf).unwrap();
    for &b in buf[..n].iter().chain(&[0]) {
        last = d.push(b);
    }
    assert_eq!(last, Fed::Dropped(Drop::Crc));
    // Too long: 300 non-zero bytes.
    let mut got = Vec::new();
    for _ in 0..300 {
        got.push(d.push(7));
    }
    got.push(d.push(0));
    assert_eq!(*got.last().unwrap(), Fed::Dropped(Drop::TooLong));
    // A run cut short by a delimiter.
    assert_eq!(d.push(5), Fed::Pending);
    assert_eq!(d.push(0), Fed::Dropped(Drop::Cobs));
    // And then a good frame.
    let f = frame_of(&Request {
        seq: 1,
        command: Command::Status,
    });
    let mut r = Fed::Pending;
    for &b in &f {
        r = d.push(b);
    }
    assert_eq!(r, Fed::Frame);
}

#[test]
fn the_estop_matcher_finds_the_estop_frame_and_nothing_else() {
    let (e, n) = estop_frame();
    let estop = &e[..n];
    let mut m = EstopMatcher::new();
    let mut hits = 0;
    // Other frames, an estop, a frame containing the estop's bytes after others.
    let mut stream = frame_of(&Request {
        seq: 3,
        command: Command::Heartbeat,
    });
    stream.extend_from_slice(estop);
    stream.extend_from_slice(&[9, 9]);
    stream.extend_from_slice(estop); // glued to garbage: not at a frame start
    stream.extend_from_slice(&frame_of(&Request {
        seq: 4,
        command: Command::Status,
    }));
    stream.push(0);
    stream.extend_from_slice(estop);
    for &b in &stream {
        if m.push(b) {
            hits += 1;
        }
    }
    assert_eq!(hits, 2);
    // The frame decoder agrees: two emergency stops in the stream.
    let stops = decode_all(&stream)
        .iter()
        .filter(|p| {
            postcard::from_bytes::<Request<'_>>(p)
                .is_ok_and(|r| r.command == Command::EmergencyStop)
        })
        .count();
    assert_eq!(stops, 2);
}

// ---- The device's state machine ----------------------------------------------------

#[derive(Default)]
struct Stage {
    pulses: Vec<BiphasicPulse>,
    zeroed: Vec<EndReason>,
}

impl Outputs for Stage {
    fn deliver(&mut self, p: &BiphasicPulse) {
        self.pulses.push(*p);
    }
    fn zero(&mut self, why: EndReason) {
        self.zeroed.push(why);
    }
}

#[derive(Default)]
struct Wire(Vec<u8>);

impl TxSink for Wire {
    fn free(&self) -> usize {
        4096usize.saturating_sub(self.0.len())
    }
    fn write(&mut self, b: &[u8]) {
        self.0.extend_from_slice(b);
    }
}

/// A host talking to a LinkDevice directly (no serial port).
struct Bench {
    dev: LinkDevice,
    rx: VecDeque<u8>,
    tx: Wire,
    stage: Stage,
    seq: u16,
    reports: Vec<Report>,
    decoder: FrameDecoder,
}

impl Bench {
    fn new() -> Self {
        Bench {
            dev: LinkDevice::new([0, 1, 0], Limits::default()).unwrap(),
            rx: VecDeque::new(),
            tx: Wire::default(),
            stage: Stage::default(),
            seq: 0,
            reports: Vec::new(),
            decoder: FrameDecoder::new(),
        }
    }

    fn step(&mut self) {
        let rx = &mut self.rx;
        self.dev
            .step(&mut || rx.pop_front(), &mut self.tx, &mut self.stage);
        for b in std::mem::take(&mut self.tx.0) {
            if self.decoder.push(b) == Fed::Frame {
                self.reports
                    .push(postcard::from_bytes(self.decoder.payload().unwrap()).unwrap());
                self.decoder.clear();
            }
        }
    }

    fn send_raw(&mut self, seq: u16, command: Command<'_>) {
        self.rx.extend(frame_of(&Request { seq, command }));
    }

    /// Sends, steps until the answer, returns it.
    fn call(&mut self, command: Command<'_>) -> Result<Reply, Refusal> {
        self.seq = self.seq.wrapping_add(1).max(1);
        let seq = self.seq;
        self.send_raw(seq, command);
        self.answer(seq)
    }

    fn answer(&mut self, seq: u16) -> Result<Reply, Refusal> {
        for _ in 0..100 {
            self.step();
            if let Some(i) = self.reports.iter().position(|r| {
                matches!(r, Report::Ack { seq: s, .. } | Report::Refused { seq: s, .. } if *s == seq)
            }) {
                return match self.reports.remove(i) {
                    Report::Ack { reply, .. } => Ok(reply),
                    Report::Refused { reason, .. } => Err(reason),
                    _ => unreachable!(),
                };
            }
        }
        panic!("no answer to {seq}");
    }

    fn upload(&mut self, bytes: &[u8]) -> Result<Reply, Refusal> {
        self.call(Command::Begin {
            len: bytes.len() as u32,
        })?;
        for (k, c) in bytes.chunks(MAX_CHUNK).enumerate() {
            self.call(Command::Chunk {
                offset: (k * MAX_CHUNK) as u32,
                data: c,
            })?;
        }
        self.call(Command::Commit)
    }

    /// Runs until the run ends, heartbeating every `beat` ticks (0: never); returns
    /// the telemetry: pulses, events, end.
    fn run(&mut self, beat: u64) -> (Vec<BiphasicPulse>, Vec<crate::safety::Event>, EndReason) {
        let mut k = 0u64;
        loop {
            if beat > 0 && k % beat == 0 && self.dev.state() == State::Running {
                self.call(Command::Heartbeat).unwrap();
            } else {
                self.step();
            }
            k += 1;
            if let Some(why) = self.reports.iter().find_map(|r| match r {
                Report::Ended { why, .. } => Some(*why),
                _ => None,
            }) {
                // Drain what is still queued.
                for _ in 0..200 {
                    self.step();
                }
                let mut p = Vec::new();
                let mut e = Vec::new();
                let mut next = None;
                for r in self.reports.drain(..) {
                    let n = match r {
                        Report::Pulse { n, pulse } => {
                            p.push(pulse);
                            n
                        }
                        Report::Event { n, event } => {
                            e.push(event.to_event().unwrap());
                            n
                        }
                        Report::Ended { n, .. } => n,
                        Report::Lost { .. } => panic!("telemetry lost"),
                        _ => continue,
                    };
                    if let Some(m) = next {
                        assert_eq!(n, m, "telemetry numbers not consecutive");
                    }
                    next = Some(n + 1);
                }
                return (p, e, why);
            }
            assert!(k < 100_000, "no end");
        }
    }
}

fn sample(t: u64, pw: f32, ma: f32, hz: f32) -> Sample<f32> {
    Sample {
        start: Micros(t),
        pulse_width: PulseWidth::new(pw).unwrap(),
        amplitude: Current::new(ma).unwrap(),
        frequency: Frequency::new(hz).unwrap(),
    }
}

/// Two channels, doublets on one, a pause, a ramp: 1.5 s.
fn pattern_bytes(end_us: u64, ma: f32) -> Vec<u8> {
    let a = [
        sample(0, 100.0, ma, 20.0),
        sample(400_000, 300.0, ma, 40.0),
        sample(900_000, 0.0, 0.0, 0.0),
        sample(1_100_000, 200.0, ma, 25.0),
    ];
    let b = [sample(0, 150.0, 20.0, 10.0)];
    let ch = [
        Channel::new(&a),
        Channel {
            samples: &b,
            train: TrainShape {
                burst: 2,
                ..TrainShape::default()
            },
        },
    ];
    let dp = DevicePattern::from_pattern(
        &Pattern {
            channels: &ch,
            end: Micros(end_us),
        },
        None,
    )
    .unwrap();
    let mut buf = vec![0u8; 4096];
    let n = device::encode(&dp, &mut buf).unwrap();
    buf.truncate(n);
    buf
}

fn reference(bytes: &[u8]) -> (Vec<BiphasicPulse>, Vec<crate::safety::Event>) {
    let dp = device::decode(bytes).unwrap();
    let ch = dp.core_channels();
    let mut p = Vec::new();
    let mut e = Vec::new();
    crate::stimulator::play(
        &Pattern {
            channels: &ch,
            end: dp.end,
        },
        Limits::default(),
        TICK_US,
        |x| p.push(*x),
        |x| e.push(*x),
    )
    .unwrap();
    (p, e)
}

#[test]
fn a_pattern_over_the_link_delivers_what_the_player_delivers() {
    let mut b = Bench::new();
    let info = b.call(Command::Hello {
        protocol: PROTOCOL_VERSION,
    });
    assert!(
        matches!(info, Ok(Reply::Info(i)) if i.protocol == PROTOCOL_VERSION && i.channels == 8)
    );
    assert_eq!(
        b.call(Command::Hello { protocol: 99 }),
        Err(Refusal::Protocol { device: 1 })
    );
    let bytes = pattern_bytes(1_500_000, 40.0);
    assert!(matches!(
        b.upload(&bytes),
        Ok(Reply::Committed { channels: 2, .. })
    ));
    assert!(matches!(
        b.call(Command::Start),
        Ok(Reply::Started { n: 0 })
    ));
    let (pulses, events, why) = b.run(100);
    assert_eq!(why, EndReason::Finished);
    let (rp, re) = reference(&bytes);
    assert!(rp.len() > 50, "{} pulses", rp.len());
    assert!(!re.is_empty());
    assert_eq!(pulses, rp);
    assert_eq!(events, re);
    // The output stage got the same pulses, and was zeroed at the end.
    assert_eq!(b.stage.pulses, rp);
    assert_eq!(b.stage.zeroed, vec![EndReason::Finished]);
    assert_eq!(b.dev.state(), State::Ready);
    // It plays again, the same.
    b.stage.pulses.clear();
    b.call(Command::Start).unwrap();
    let (again, _, _) = b.run(100);
    assert_eq!(again, rp);
}

#[test]
fn a_bad_upload_is_refused_and_what_plays_is_untouched() {
    let mut b = Bench::new();
    let good = pattern_bytes(1_500_000, 40.0);
    b.upload(&good).unwrap();
    let committed = b.dev.committed().unwrap().clone();
    // A flipped bit: refused with the CRC named.
    let mut bad = good.clone();
    bad[good.len() / 2] ^= 0x10;
    assert!(matches!(
        b.upload(&bad),
        Err(Refusal::Pattern(PatternRefusal::BadCrc { .. }))
    ));
    assert_eq!(b.dev.committed(), Some(&committed));
    // Truncated: the commit comes before the last bytes.
    b.call(Command::Begin {
        len: good.len() as u32,
    })
    .unwrap();
    b.call(Command::Chunk {
        offset: 0,
        data: &good[..40],
    })
    .unwrap();
    assert_eq!(
        b.call(Command::Chunk {
            offset: 50,
            data: &good[50..60],
        }),
        Err(Refusal::BadChunk { expected: 40 })
    );
    assert_eq!(
        b.call(Command::Commit),
        Err(Refusal::Pattern(PatternRefusal::Incomplete {
            received: 40,
            len: good.len() as u32
        }))
    );
    assert_eq!(b.dev.committed(), Some(&committed));
    // Over the limits (120 mA against 100): refused whole at the commit.
    assert!(matches!(
        b.upload(&pattern_bytes(1_500_000, 120.0)),
        Err(Refusal::Pattern(PatternRefusal::BreaksLimits {
            channel: 0,
            ..
        }))
    ));
    assert_eq!(b.dev.committed(), Some(&committed));
    assert_eq!(b.call(Command::Commit), Err(Refusal::NoUpload));
    // While it plays: an upload goes into the other buffer, a commit is refused, and
    // what plays is what was committed before.
    b.call(Command::Start).unwrap();
    let other = pattern_bytes(600_000, 30.0);
    assert_eq!(b.upload(&other), Err(Refusal::Running));
    let (pulses, _, why) = b.run(100);
    assert_eq!(why, EndReason::Finished);
    assert_eq!(pulses, reference(&good).0);
}

#[test]
fn the_emergency_stop_latches_and_nothing_follows_it() {
    let mut b = Bench::new();
    b.upload(&pattern_bytes(1_500_000, 40.0)).unwrap();
    b.call(Command::Start).unwrap();
    for _ in 0..300 {
        b.step();
    }
    let before = b.stage.pulses.len();
    assert!(before > 5);
    let (e, n) = estop_frame();
    b.rx.extend(&e[..n]);
    b.step(); // received and done in this tick
    assert_eq!(b.dev.state(), State::EmergencyStopped);
    assert_eq!(b.stage.zeroed, vec![EndReason::EmergencyStop]);
    let stopped_at = b.dev.now_us();
    for _ in 0..500 {
        b.step();
    }
    assert_eq!(
        b.stage.pulses.len(),
        before,
        "a pulse after the emergency stop"
    );
    assert!(b.stage.pulses.iter().all(|p| p.t_us < stopped_at));
    assert!(b.reports.iter().any(|r| matches!(
        r,
        Report::Event { event, .. } if event.reason == Reason::EmergencyStop as u8
    )));
    assert_eq!(b.call(Command::Start), Err(Refusal::EmergencyStopLatched));
    b.call(Command::Rearm).unwrap();
    assert_eq!(b.dev.state(), State::Ready);
    assert!(b.call(Command::Start).is_ok());
}

#[test]
fn without_heartbeats_the_watchdog_zeroes_the_outputs_within_its_timeout() {
    let mut b = Bench::new();
    b.upload(&pattern_bytes(3_000_000, 40.0)).unwrap();
    b.call(Command::Start).unwrap();
    let (pulses, events, why) = b.run(0);
    assert_eq!(why, EndReason::Watchdog);
    assert_eq!(b.stage.zeroed, vec![EndReason::Watchdog]);
    let trip = events
        .iter()
        .find(|e| e.reason == Reason::WatchdogTrip)
        .unwrap();
    // Fed at 0 (start); 1 s timeout; tripped by the first tick after it.
    assert!(
        trip.t_us > 1_000_000 && trip.t_us <= 1_001_000 + 1_000,
        "{}",
        trip.t_us
    );
    assert!(pulses.iter().all(|p| p.t_us < trip.t_us));
    assert_eq!(b.call(Command::Start), Err(Refusal::WatchdogTripped));
}

#[test]
fn a_retransmitted_request_is_answered_again_not_done_again() {
    let mut b = Bench::new();
    b.upload(&pattern_bytes(1_500_000, 40.0)).unwrap();
    b.send_raw(500, Command::Start);
    let first = b.answer(500);
    assert!(matches!(first, Ok(Reply::Started { .. })));
    for _ in 0..200 {
        b.step();
    }
    let pulses = b.stage.pulses.len();
    b.send_raw(500, Command::Start); // the host did not see the answer
    assert_eq!(b.answer(500), first);
    assert_eq!(b.dev.state(), State::Running);
    // Not restarted: the run's clock went on.
    assert!(b.dev.status().run_us > 200_000);
    // A new number is a new request.
    b.send_raw(501, Command::Start);
    assert_eq!(b.answer(501), Err(Refusal::Running));
    assert!(b.stage.pulses.len() >= pulses);
}

#[test]
fn limits_only_tighten() {
    let mut b = Bench::new();
    let mut loose = ChannelLimits::SURFACE;
    loose.max_amplitude_ua = 130_000;
    loose.max_phase_width_us = 200;
    b.call(Command::TightenChannel {
        channel: 0,
        limits: loose,
    })
    .unwrap();
    let Ok(Reply::ChannelLimits { limits, .. }) = b.call(Command::GetChannelLimits { channel: 0 })
    else {
        panic!()
    };
    assert_eq!(limits.max_amplitude_ua, 100_000); // not loosened
    assert_eq!(limits.max_phase_width_us, 200); // tightened
                                                // A pattern at 300 µs no longer passes on channel 0.
    assert!(matches!(
        b.upload(&pattern_bytes(1_500_000, 40.0)),
        Err(Refusal::Pattern(PatternRefusal::BreaksLimits { .. }))
    ));
    assert_eq!(
        b.call(Command::GetChannelLimits { channel: 8 }),
        Err(Refusal::UnknownChannel { channel: 8 })
    );
    // An inconsistent result (lowest frequency above the highest) is refused whole.
    let mut odd = ChannelLimits::SURFACE;
    odd.min_frequency_mhz = 150_000;
    odd.max_frequency_mhz = 150_000;
    assert!(matches!(
        b.call(Command::TightenChannel {
            channel: 1,
            limits: odd
        }),
        Err(Refusal::BadLimits {
            channel: Some(1),
            ..
        })
    ));
    assert_eq!(b.dev.limits().channels[1], ChannelLimits::SURFACE);
    b.call(Command::TightenDevice {
        limits: DeviceLimits {
            channel_count: 8,
            watchdog_timeout_us: 200_000,
            min_channel_gap_us: 0,
            max_schedule_delay_us: 100_000,
        },
    })
    .unwrap();
    let l = b.dev.limits();
    assert_eq!(
        (
            l.watchdog_timeout_us,
            l.min_channel_gap_us,
            l.max_schedule_delay_us
        ),
        (200_000, 100, 2_000)
    );
}

#[test]
fn a_frame_that_does_not_parse_is_refused_with_its_number() {
    let mut b = Bench::new();
    // seq 9, then an unknown command index 200.
    let mut buf = [0u8; 64];
    let payload = [9u8, 200, 1];
    let mut p = payload.to_vec();
    p.extend_from_slice(&device::crc32(&payload).to_le_bytes());
    let n = cobs::try_encode(&p, &mut buf).unwrap();
    b.rx.extend(&buf[..n]);
    b.rx.push_back(0);
    assert_eq!(b.answer(9), Err(Refusal::Malformed));
    assert_eq!(b.dev.status().frames, 1);
    // Garbage is dropped and counted; the next request is answered.
    b.rx.extend([1u8, 2, 3, 0, 0x55, 0x66, 0]);
    assert!(b.call(Command::Status).is_ok());
    assert!(b.dev.status().dropped >= 2);
}

#[test]
fn a_non_urgent_frame_waits_for_a_tick_without_a_pulse() {
    let mut b = Bench::new();
    b.upload(&pattern_bytes(1_500_000, 40.0)).unwrap();
    b.call(Command::Start).unwrap();
    // Step to just before a tick with a pulse due.
    loop {
        let due = b.dev.player().unwrap().next_pulse_us().unwrap();
        if due >= b.dev.status().run_us && due < b.dev.status().run_us + u64::from(TICK_US) {
            break;
        }
        b.step();
    }
    let offered = b.dev.player().unwrap().next_pulse_us();
    // An urgent request is answered in that tick, another waits for the next tick
    // without a pulse.
    b.send_raw(77, Command::GetDeviceLimits);
    b.step();
    assert_ne!(b.dev.player().unwrap().next_pulse_us(), offered);
    assert!(!b
        .reports
        .iter()
        .any(|r| matches!(r, Report::Ack { seq: 77, .. })));
    b.answer(77).unwrap();
    let due = b.dev.player().unwrap().next_pulse_us().unwrap();
    assert!(
        due >= b.dev.status().run_us,
        "answered in a tick with a pulse"
    );
    loop {
        let due = b.dev.player().unwrap().next_pulse_us().unwrap();
        if due >= b.dev.status().run_us && due < b.dev.status().run_us + u64::from(TICK_US) {
            break;
        }
        b.step();
    }
    b.send_raw(78, Command::Status);
    b.step();
    assert!(b
        .reports
        .iter()
        .any(|r| matches!(r, Report::Ack { seq: 78, .. })));
}

/// The device's state leaves room in the firmware's RAM budget (40 KiB with the stack
/// and the rest) for 6 KiB of stack: measured on the host, whose `usize` and pointers
/// are twice the MCU's, so an upper bound of the MCU's size.
#[test]
fn the_device_state_fits_in_34_kib() {
    let n = core::mem::size_of::<LinkDevice>();
    std::println!(
        "LinkDevice {n} B (DevicePattern {} B, Player {} B, StreamDecoder {} B)",
        core::mem::size_of::<DevicePattern>(),
        core::mem::size_of::<crate::stimulator::Player<f32>>(),
        core::mem::size_of::<crate::device::StreamDecoder>()
    );
    assert!(n <= 34 * 1024, "{n} B");
}

#[test]
fn the_estop_frame_is_fixed_and_short() {
    let (f, n) = estop_frame();
    std::println!("estop frame: {:02x?}", &f[..n]);
    assert_eq!(n, 8);
    assert_eq!(decode_all(&f[..n]).len(), 1);
}
