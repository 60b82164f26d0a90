//! The device link over a pseudo-terminal to the simulated device (the core's
//! `LinkDevice`, what the firmware runs), with a fault-injecting port between the
//! client and the terminal: bytes from the host dropped, corrupted, duplicated,
//! delayed, frames cut short. Checked: every command still gets through (retransmission,
//! the device answering a repeated number without doing it again); what the device
//! delivered is byte for byte the host's `supervise`; a corrupted or truncated upload is
//! refused with its reason and the committed pattern still plays; the emergency stop's
//! acknowledgement latency; the watchdog stops a run whose heartbeats stop, within its
//! timeout; a new connection after a lost one takes the device over.

use std::io::{Read, Write};
use std::sync::atomic::AtomicBool;
use std::time::{Duration, Instant};

use myostim_core::link::{Command, EndReason, PatternRefusal, Refusal, Reply, State, MAX_CHUNK};
use myostim_core::safety::Limits;
use myostim_host::link::{self, open_port, Client, LinkError, Port, RunOptions, SimDevice};
use myostim_host::pattern::StimPattern;
use myostim_host::supervise;

/// xorshift64*.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    fn chance(&mut self, per_mille: u64) -> bool {
        self.next() % 1000 < per_mille
    }
}

/// Faults on what the host writes (per mille per byte, and per write for the cut).
#[derive(Clone, Copy)]
struct Faults {
    drop: u64,
    corrupt: u64,
    duplicate: u64,
    delay: u64,
    truncate: u64,
}

struct Faulty {
    inner: Box<dyn Port>,
    rng: Rng,
    f: Faults,
    /// Bytes written and faults made.
    counts: [u64; 6],
}

impl Read for Faulty {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        self.inner.read(buf)
    }
}

impl Write for Faulty {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let mut out = Vec::with_capacity(buf.len() + 4);
        let cut = if self.rng.chance(self.f.truncate) {
            self.counts[5] += 1;
            (self.rng.next() as usize) % buf.len().max(1)
        } else {
            buf.len()
        };
        for &b in &buf[..cut] {
            self.counts[0] += 1;
            if self.rng.chance(self.f.drop) {
                self.counts[1] += 1;
                continue;
            }
            if self.rng.chance(self.f.corrupt) {
                self.counts[2] += 1;
                out.push(b ^ (1 << (self.rng.next() % 8)));
                continue;
            }
            out.push(b);
            if self.rng.chance(self.f.duplicate) {
                self.counts[3] += 1;
                out.push(b);
            }
        }
        if self.rng.chance(self.f.delay) {
            self.counts[4] += 1;
            std::thread::sleep(Duration::from_millis(self.rng.next() % 30));
        }
        self.inner.write_all(&out)?;
        Ok(buf.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.inner.flush()
    }
}

fn golden(name: &str) -> (Vec<u8>, StimPattern) {
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/golden/supervise/");
    let p = StimPattern::load(std::path::Path::new(&format!("{root}{name}.json"))).unwrap();
    (supervise::encode(&p, None).unwrap(), p)
}

fn csv(
    pulses: &[myostim_core::stim::BiphasicPulse],
    events: &[myostim_core::safety::Event],
) -> (String, String) {
    let mut a = Vec::new();
    supervise::write_pulses_csv(pulses, &mut a).unwrap();
    let mut b = Vec::new();
    supervise::write_events_csv(events, &mut b).unwrap();
    (String::from_utf8(a).unwrap(), String::from_utf8(b).unwrap())
}

fn client(dev: &SimDevice, f: Option<Faults>, seed: u64) -> Client {
    let p = open_port(dev.port()).unwrap();
    let port: Box<dyn Port> = match f {
        Some(f) => Box::new(Faulty {
            inner: p,
            rng: Rng(seed | 1),
            f,
            counts: [0; 6],
        }),
        None => p,
    };
    let mut c = Client::new(port);
    c.timeout = Duration::from_millis(60);
    c.attempts = 40;
    c
}

#[test]
fn through_a_faulty_line_every_command_gets_through_and_the_delivery_is_exact() {
    let dev = SimDevice::start(Limits::default()).unwrap();
    let faults = Faults {
        drop: 8,
        corrupt: 8,
        duplicate: 8,
        delay: 30,
        truncate: 20,
    };
    let mut c = client(&dev, Some(faults), 0x1234_5678);
    let (bytes, p) = golden("two_channels_doublets_ramps");
    let stop = AtomicBool::new(false);
    let r = link::run(&mut c, &bytes, p.end.0, &RunOptions::default(), &stop).unwrap();
    assert!(
        c.stats.retransmitted > 0,
        "no fault hit a request: {:?}",
        c.stats
    );
    assert_eq!(r.telemetry.lost, 0);
    assert_eq!(r.telemetry.ended.map(|e| e.0), Some(EndReason::Finished));
    let host = supervise::supervise(&p, &Limits::default(), 1000).unwrap();
    assert_eq!(
        csv(&r.telemetry.pulses, &r.telemetry.events),
        csv(&host.pulses, &host.events)
    );
    println!("faulty line: {:?}", c.stats);
}

#[test]
fn a_corrupted_or_truncated_upload_is_refused_and_the_committed_pattern_plays() {
    let dev = SimDevice::start(Limits::default()).unwrap();
    let mut c = client(&dev, None, 0);
    c.hello().unwrap();
    let (good, p) = golden("quadriceps_ramp_20hz");
    link::upload(&mut c, &good).unwrap();
    // A flipped bit: refused with the CRC named.
    let mut bad = good.clone();
    let mid = bad.len() / 2;
    bad[mid] ^= 0x10;
    let e = link::upload(&mut c, &bad).unwrap_err();
    assert!(
        matches!(
            &e,
            LinkError::Refused {
                reason: Refusal::Pattern(PatternRefusal::BadCrc { .. }),
                ..
            }
        ),
        "{e}"
    );
    assert!(e.to_string().contains("bad CRC"), "{e}");
    // Truncated: the commit before the last chunk.
    c.call(Command::Begin {
        len: good.len() as u32,
    })
    .unwrap();
    c.call(Command::Chunk {
        offset: 0,
        data: &good[..MAX_CHUNK],
    })
    .unwrap();
    let e = c.call(Command::Commit).unwrap_err();
    assert!(e.to_string().contains("incomplete"), "{e}");
    // What plays is the pattern committed before.
    let stop = AtomicBool::new(false);
    // `run` uploads again: play the committed one by hand instead.
    let first = match c.call(Command::Start).unwrap() {
        Reply::Started { n } => n,
        other => panic!("{other:?}"),
    };
    let mut t = link::Telemetry::starting_at(first);
    let t0 = Instant::now();
    let mut beat = Instant::now();
    while t.ended.is_none() && t0.elapsed() < Duration::from_secs(15) {
        if beat.elapsed() > Duration::from_millis(100) {
            c.call(Command::Heartbeat).unwrap();
            beat = Instant::now();
        }
        c.poll(Duration::from_millis(5)).unwrap();
        for r in c.take_reports() {
            t.absorb(&r);
        }
    }
    let _ = stop;
    let host = supervise::supervise(&p, &Limits::default(), 1000).unwrap();
    assert_eq!(csv(&t.pulses, &t.events), csv(&host.pulses, &host.events));
}

#[test]
fn emergency_stop_latency_watchdog_and_reconnection() {
    let dev = SimDevice::start(Limits::default()).unwrap();
    let (bytes, _) = golden("quadriceps_ramp_20hz");
    {
        let mut c = client(&dev, None, 0);
        c.hello().unwrap();
        link::upload(&mut c, &bytes).unwrap();
        // Emergency stops while playing: acknowledged, latched, nothing after them.
        let mut lat = Vec::new();
        for _ in 0..20 {
            c.call(Command::Rearm).unwrap();
            c.call(Command::Start).unwrap();
            std::thread::sleep(Duration::from_millis(30));
            lat.push(c.emergency_stop().unwrap());
            let Reply::Status(s) = c.call(Command::Status).unwrap() else {
                panic!()
            };
            assert_eq!(s.state, State::EmergencyStopped);
        }
        lat.sort();
        let ms = |d: &Duration| d.as_secs_f64() * 1e3;
        println!(
            "estop() to acknowledgement over the pty: min {:.3} ms, median {:.3} ms, max {:.3} ms (20 stops)",
            ms(&lat[0]),
            ms(&lat[10]),
            ms(&lat[19])
        );
        assert!(lat[19] < Duration::from_millis(50), "{lat:?}");
        // Start, then silence: the watchdog (1 s) stops the run.
        c.call(Command::Rearm).unwrap();
        c.call(Command::Start).unwrap();
        // The connection is dropped here: a lost link.
    }
    std::thread::sleep(Duration::from_millis(1300));
    let mut c = client(&dev, None, 0);
    c.hello().unwrap();
    let Reply::Status(s) = c.call(Command::Status).unwrap() else {
        panic!()
    };
    assert_eq!(s.state, State::WatchdogTripped);
    // Tripped by the first tick after 1 s without a heartbeat (the run's clock stops
    // at its end).
    assert!(s.run_us > 1_000_000 && s.run_us <= 1_002_000, "{s:?}");
    // The new connection takes over: re-arm and play.
    c.call(Command::Rearm).unwrap();
    assert!(matches!(
        c.call(Command::Start).unwrap(),
        Reply::Started { .. }
    ));
    c.emergency_stop().unwrap();
}
