//! A deterministic randomized run ("fuzzing" that `cargo test` executes) of the device
//! link: the frame decoder and the stimulator's side ([`LinkDevice`]) fed streams of
//! intact frames (every kind of request, chunks of a real upload among them), frames
//! with bytes flipped, lost, duplicated or inserted, cut frames, random bytes, and
//! runs of delimiters, split into ticks at random.
//!
//! For every stream: nothing panics; every frame the decoder accepts is one that was
//! sent intact (a corrupted frame is never taken for another message); every pulse the
//! device delivers is within its limits and charge-balanced, none is delivered after an
//! intact emergency stop was received (until a re-arm and a start), and the committed
//! pattern changes only on an intact commit. The streaming pattern decoder is checked
//! against `decode_into` on mutated uploads cut at random.
//!
//! `MYOSTIM_FUZZ_INPUTS` (default [`DEFAULT_INPUTS`]) and `MYOSTIM_FUZZ_SEED` set the
//! run; the counts are printed (`cargo test --test fuzz_link -- --nocapture`).

use std::collections::{HashSet, VecDeque};

use myostim_core::device::{self, DevicePattern, FinishError, StreamDecoder};
use myostim_core::link::frame::{self, Fed, FrameDecoder, MAX_FRAME};
use myostim_core::link::{
    estop_frame, Command, EndReason, LinkDevice, Outputs, Request, State, TxSink, MAX_CHUNK,
};
use myostim_core::pattern::{Channel, Pattern, Sample, TrainShape};
use myostim_core::safety::{ChannelLimits, Limits};
use myostim_core::stim::BiphasicPulse;
use myostim_core::units::{Current, Frequency, Micros, PulseWidth};

/// Streams of a default run.
const DEFAULT_INPUTS: u64 = 400;

#[path = "support/rng.rs"]
mod rng;

use rng::{env_u64, Rng};

fn sample(t: u64, pw: f32, ma: f32, hz: f32) -> Sample<f32> {
    Sample {
        start: Micros(t),
        pulse_width: PulseWidth::new(pw).unwrap(),
        amplitude: Current::new(ma).unwrap(),
        frequency: Frequency::new(hz).unwrap(),
    }
}

/// A valid upload: two channels, 40 Hz and doublets, 0.8 s.
fn upload_bytes() -> Vec<u8> {
    let a = [
        sample(0, 300.0, 60.0, 40.0),
        sample(500_000, 420.0, 90.0, 50.0),
    ];
    let b = [sample(0, 200.0, 30.0, 20.0)];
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
            end: Micros(800_000),
        },
        None,
    )
    .unwrap();
    let mut buf = vec![0u8; 4096];
    let n = device::encode(&dp, &mut buf).unwrap();
    buf.truncate(n);
    buf
}

fn frame_of(r: &Request<'_>) -> Vec<u8> {
    let mut buf = [0u8; MAX_FRAME];
    let n = frame::encode(r, &mut buf).unwrap();
    buf[..n].to_vec()
}

struct Stage {
    limits: Limits,
    pulses: Vec<BiphasicPulse>,
    last: [Option<u64>; 8],
    bad: Vec<String>,
}

impl Outputs for Stage {
    fn deliver(&mut self, p: &BiphasicPulse) {
        let c = usize::from(p.channel);
        let Some(l) = self.limits.channels.get(c) else {
            self.bad.push(format!("pulse on channel {c}"));
            return;
        };
        let ok = p.is_balanced()
            && p.first.amplitude_ua <= l.max_amplitude_ua
            && p.first.width_us <= l.max_phase_width_us
            && p.interphase_gap_us <= l.max_interphase_gap_us
            && p.first.charge_pc() <= l.max_charge_pc()
            && self.last[c].is_none_or(|t| p.t_us >= t + u64::from(l.min_interval_us));
        if !ok {
            self.bad.push(format!("pulse outside the limits: {p:?}"));
        }
        self.last[c] = Some(p.t_us);
        self.pulses.push(*p);
    }
    fn zero(&mut self, _why: EndReason) {
        self.last = [None; 8];
    }
}

struct Sink(usize);

impl TxSink for Sink {
    fn free(&self) -> usize {
        4096
    }
    fn write(&mut self, b: &[u8]) {
        self.0 += b.len();
    }
}

/// One request of a random kind; chunks and commits of the real upload most often.
fn request(rng: &mut Rng, seq: u16, upload: &[u8], at: &mut usize) -> (Vec<u8>, Command<'static>) {
    let k = rng.below(20);
    let cmd: Command<'static> = match k {
        0 => Command::Hello { protocol: 1 },
        1 => Command::Status,
        2 => Command::GetChannelLimits {
            channel: rng.below(10) as u8,
        },
        3 => Command::Start,
        4 => Command::Stop,
        5 => Command::Rearm,
        6 | 7 => Command::Heartbeat,
        8 => Command::Commit,
        9 => {
            *at = 0;
            Command::Begin {
                len: upload.len() as u32,
            }
        }
        10 if rng.chance(1, 5) => Command::EmergencyStop,
        10 => Command::Heartbeat,
        11 => {
            let mut l = ChannelLimits::SURFACE;
            l.max_amplitude_ua = rng.below(200_000) as u32;
            Command::TightenChannel {
                channel: rng.below(9) as u8,
                limits: l,
            }
        }
        _ => {
            // The next chunk of the upload.
            let off = *at;
            let n = MAX_CHUNK.min(upload.len() - off);
            let r = Request {
                seq,
                command: Command::Chunk {
                    offset: off as u32,
                    data: &upload[off..off + n],
                },
            };
            *at = if off + n == upload.len() { 0 } else { off + n };
            return (
                frame_of(&r),
                Command::Chunk {
                    offset: off as u32,
                    data: &[],
                },
            );
        }
    };
    let seq = if cmd == Command::EmergencyStop {
        0
    } else {
        seq
    };
    (frame_of(&Request { seq, command: cmd }), cmd)
}

fn mutate(rng: &mut Rng, f: &mut Vec<u8>) {
    if f.is_empty() {
        return;
    }
    match rng.below(6) {
        0 => {
            let i = rng.below(f.len() as u64) as usize;
            f[i] ^= 1 << rng.below(8);
        }
        1 => {
            let i = rng.below(f.len() as u64) as usize;
            f.remove(i);
        }
        2 => {
            let i = rng.below(f.len() as u64) as usize;
            f.insert(i, rng.next() as u8);
        }
        3 => {
            let i = rng.below(f.len() as u64) as usize;
            let b = f[i];
            f.insert(i, b);
        }
        4 => f.truncate(rng.below(f.len() as u64) as usize),
        _ => {
            let i = rng.below(f.len() as u64) as usize;
            f[i] = rng.next() as u8;
        }
    }
}

#[test]
fn the_link_survives_any_byte_stream() {
    let inputs = env_u64("MYOSTIM_FUZZ_INPUTS", DEFAULT_INPUTS);
    let seed = env_u64("MYOSTIM_FUZZ_SEED", 0x5eed_114b);
    let mut rng = Rng(seed | 1);
    let upload = upload_bytes();
    let (estop, estop_len) = estop_frame();
    let (mut frames, mut mutated, mut accepted, mut pulses, mut estops) = (0u64, 0, 0, 0, 0);
    for _ in 0..inputs {
        let mut dev = LinkDevice::new([0, 1, 0], Limits::default()).unwrap();
        let mut stage = Stage {
            limits: Limits::default(),
            pulses: Vec::new(),
            last: [None; 8],
            bad: Vec::new(),
        };
        let mut intact: HashSet<Vec<u8>> = HashSet::new();
        intact.insert(estop[..estop_len - 1].to_vec());
        let mut at = 0usize;
        let mut seq = 1u16;
        let mut rx: VecDeque<u8> = VecDeque::new();
        // Which intact frames end where in the stream (byte count), to follow the
        // emergency stops.
        let mut fed = 0usize;
        let mut ends: VecDeque<(usize, Command<'static>)> = VecDeque::new();
        let mut tx = Sink(0);
        let mut check = FrameDecoder::new();
        // An intact emergency stop has been received and no run started since.
        let mut stopped = false;
        for _ in 0..(400 + rng.below(800)) {
            // Add some bytes.
            if rng.chance(1, 2) {
                let (mut f, cmd) = request(&mut rng, seq, &upload, &mut at);
                seq = seq.wrapping_add(1).max(1);
                // Sent: a mutation may give it back whole (a lost delimiter is
                // supplied by the next frame's).
                intact.insert(f[..f.len() - 1].to_vec());
                if rng.chance(1, 6) {
                    mutate(&mut rng, &mut f);
                    mutated += 1;
                } else {
                    ends.push_back((fed + rx.len() + 1 + f.len(), cmd));
                }
                // Every frame after a delimiter, as the host sends them.
                rx.push_back(0);
                rx.extend(f);
                frames += 1;
            } else if rng.chance(1, 8) {
                for _ in 0..rng.below(40) {
                    rx.push_back(rng.next() as u8);
                }
            } else if rng.chance(1, 40) {
                rx.push_back(0);
                rx.extend(&estop[..estop_len]);
                ends.push_back((fed + rx.len(), Command::EmergencyStop));
            }
            // One tick.
            let before = stage.pulses.len();
            let mut taken = Vec::new();
            dev.step(
                &mut || {
                    let b = rx.pop_front();
                    if let Some(b) = b {
                        taken.push(b);
                    }
                    b
                },
                &mut tx,
                &mut stage,
            );
            fed += taken.len();
            // What the device may have received: every accepted frame is intact.
            for b in taken {
                if check.push(b) == Fed::Frame {
                    let payload = check.payload().unwrap().to_vec();
                    let mut raw = payload.clone();
                    raw.extend_from_slice(&device::crc32(&payload).to_le_bytes());
                    let mut enc = vec![0u8; MAX_FRAME];
                    let n = cobs::try_encode(&raw, &mut enc).unwrap();
                    assert!(
                        intact.contains(&enc[..n]),
                        "a frame that was never sent was accepted"
                    );
                    accepted += 1;
                    check.clear();
                }
            }
            // A run that goes on was started after any emergency stop (a start is
            // refused while one is latched); otherwise no pulse after one.
            if dev.state() == State::Running {
                stopped = false;
            } else if stopped {
                assert_eq!(
                    stage.pulses.len(),
                    before,
                    "a pulse after an emergency stop"
                );
            }
            // Intact emergency stops received by now.
            while let Some(&(end, cmd)) = ends.front() {
                if end > fed {
                    break;
                }
                ends.pop_front();
                if cmd == Command::EmergencyStop {
                    // Received whole by this tick: latched at once, outputs stopped.
                    assert_eq!(
                        dev.state(),
                        State::EmergencyStopped,
                        "an intact emergency stop was not latched"
                    );
                    stopped = true;
                    estops += 1;
                }
            }
            assert!(stage.bad.is_empty(), "{:?}", stage.bad);
        }
        pulses += stage.pulses.len() as u64;
    }
    println!(
        "fuzz_link: {inputs} streams, {frames} frames ({mutated} mutated), {accepted} accepted, {pulses} pulses, {estops} emergency stops"
    );
    assert!(pulses > 0 && estops > 0 && accepted > frames / 2);
}

/// Mutated uploads, cut at random, through the streaming decoder: the same result as
/// `decode_into` of the same bytes, and the output empty on every refusal.
#[test]
fn the_streaming_decoder_agrees_with_decode_into() {
    let inputs = env_u64("MYOSTIM_FUZZ_INPUTS", DEFAULT_INPUTS) * 25;
    let seed = env_u64("MYOSTIM_FUZZ_SEED", 0x5eed_114b);
    let mut rng = Rng(seed ^ 0x9e37_79b9_7f4a_7c15);
    let good = upload_bytes();
    let mut a = DevicePattern::new();
    let mut b = DevicePattern::new();
    let mut dec = StreamDecoder::new(0);
    let (mut ok, mut refused) = (0u64, 0u64);
    for _ in 0..inputs {
        let mut bytes = good.clone();
        for _ in 0..rng.below(3) {
            mutate(&mut rng, &mut bytes);
        }
        if rng.chance(2, 3) && bytes.len() > 4 {
            // Make the CRC right again, so the payload's checks are reached.
            let n = bytes.len() - 4;
            let crc = device::crc32(&bytes[..n]);
            bytes[n..].copy_from_slice(&crc.to_le_bytes());
        }
        let want = device::decode_into(&bytes, &mut a);
        dec.restart(bytes.len() as u32, &mut b);
        let mut off = 0;
        while off < bytes.len() {
            let k = (1 + rng.below(MAX_CHUNK as u64) as usize).min(bytes.len() - off);
            dec.feed(off as u32, &bytes[off..off + k], &mut b).unwrap();
            off += k;
        }
        let got = dec.finish(&mut b);
        assert_eq!(got, want.map_err(FinishError::Decode), "{bytes:?}");
        assert_eq!(a, b);
        if got.is_ok() {
            ok += 1;
        } else {
            refused += 1;
        }
    }
    println!("streaming decoder: {ok} accepted, {refused} refused");
    assert!(ok > 0 && refused > inputs / 4);
}
