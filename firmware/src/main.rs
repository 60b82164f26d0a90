//! # myostim stimulator firmware (Cortex-M4F)
//!
//! Obtains a pattern in device form (version byte, postcard, CRC-32), decodes and
//! validates it whole, and plays it through the core's scheduler and safety supervisor
//! (`myostim_core::stimulator::Stimulator`, the code the host's `myostim pattern
//! supervise` runs) at a fixed tick of 1 ms, every emitted pulse going to an
//! [`output::OutputStage`]. The watchdog is fed by the host link's keep-alive and the
//! emergency stop input is wired to the supervisor; when either disables the outputs
//! they are driven to zero. A panic drives them to zero too, then halts.
//!
//! This build is the QEMU board (`qemu-system-arm -M mps2-an386`): the pattern file
//! and the fault injections come from the semihosting command line, the output stage
//! logs over semihosting (`output` module docs), and the run ends with a semihosting
//! exit status, so a run is a test (`qemu-test.sh`). See `docs/firmware.md`.
//!
//! Command line (semihosting `arg=`s; the first is the program name):
//!
//! ```text
//! myostim-fw [PATTERN.bin] [--starve-at-us T] [--estop-at-us T] [--rearm-at-us T]
//!            [--panic-at-us T] [--knee]
//! ```
//!
//! Exit status: 0 played to the end; 2 pattern refused (nothing played); 3 outputs
//! disabled at the end (watchdog or emergency stop); 4 bad command line or unreadable
//! file; 101 panic.
#![no_std]
#![no_main]

mod output;
mod report;
mod semihost;

use core::panic::PanicInfo;

use cortex_m_rt::entry;
use myostim_core::device::{self, DevicePattern};
use myostim_core::knee::{KneeParams, KneeSimulator, MuscleInputs, SimConfig};
use myostim_core::pattern::Pattern;
use myostim_core::safety::Limits;
use myostim_core::stimulator::Stimulator;

use output::{EventQueue, Log, LoggedStage, OutputStage, ZeroReason};

/// The player's tick (µs): the period of the board's tick timer, and the host's
/// `pattern supervise` default.
const TICK_US: u32 = 1000;
/// The largest device-form file accepted (bytes): 512 samples of at most 22 bytes, the
/// channels and the limits.
const MAX_FILE: usize = 12 * 1024;
/// How often the knee observer logs its state (steps of 1 ms).
const KNEE_LOG_EVERY: u64 = 100;

/// Exit statuses.
mod status {
    pub const PLAYED: u32 = 0;
    pub const REFUSED: u32 = 2;
    pub const OUTPUTS_DISABLED: u32 = 3;
    pub const USAGE: u32 = 4;
    pub const PANIC: u32 = 101;
}

/// What the command line asks for.
#[derive(Debug, Default, Clone, Copy)]
struct Options<'a> {
    pattern: Option<&'a [u8]>,
    starve_at_us: Option<u64>,
    estop_at_us: Option<u64>,
    rearm_at_us: Option<u64>,
    panic_at_us: Option<u64>,
    knee: bool,
}

fn parse_u64(s: &[u8]) -> Option<u64> {
    if s.is_empty() {
        return None;
    }
    s.iter().try_fold(0u64, |acc, &c| {
        if c.is_ascii_digit() {
            acc.checked_mul(10)?.checked_add(u64::from(c - b'0'))
        } else {
            None
        }
    })
}

fn parse<'c>(cmdline: &'c [u8], log: &mut Log) -> Option<Options<'c>> {
    let mut o = Options::default();
    // The first word is the program (or, with no arguments, the kernel's) name.
    let mut words = cmdline
        .split(|&c| c == b' ' || c == 0)
        .filter(|w| !w.is_empty())
        .skip(1);
    while let Some(w) = words.next() {
        let slot = match w {
            b"--starve-at-us" => &mut o.starve_at_us,
            b"--estop-at-us" => &mut o.estop_at_us,
            b"--rearm-at-us" => &mut o.rearm_at_us,
            b"--panic-at-us" => &mut o.panic_at_us,
            b"--knee" => {
                o.knee = true;
                continue;
            }
            _ if w.first() == Some(&b'-') => {
                log.part(format_args!("x,usage: unknown option '"));
                log.bytes(w);
                log.line(format_args!("'"));
                return None;
            }
            _ => {
                if o.pattern.is_some() {
                    log.line(format_args!("x,usage: more than one pattern file"));
                    return None;
                }
                o.pattern = Some(w);
                continue;
            }
        };
        match words.next().and_then(parse_u64) {
            Some(v) => *slot = Some(v),
            None => {
                log.part(format_args!("x,usage: '"));
                log.bytes(w);
                log.line(format_args!("' needs a time in whole µs"));
                return None;
            }
        }
    }
    Some(o)
}

/// The built-in demo pattern in device form (played when no file is given), written by
/// `build.rs` with the core's encoder: it goes through the same decoding as a file.
static DEMO: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/demo.bin"));

/// The pulses' clock: the tick timer's count × the tick. Under QEMU the loop steps it
/// once per iteration (QEMU's timing is not real time; a board waits for its timer).
#[inline(never)]
fn play(dp: &DevicePattern, o: &Options<'_>, log: &mut Log) -> u32 {
    let device_limits = Limits::default();
    let limits = match &dp.limits {
        Some(embedded) => device_limits.tighten(embedded),
        None => device_limits,
    };
    let channels = dp.core_channels();
    let pattern = Pattern {
        channels: &channels,
        end: dp.end,
    };
    // The simulator and the observer are used where `new` left them (borrowed out of
    // their `Result`s, not moved out): a move would be a second copy of a few KiB on
    // the stack.
    let mut made = Stimulator::new(&pattern, limits);
    let stim = match &mut made {
        Ok(s) => s,
        Err(e) => {
            log.line(format_args!("x,pattern refused: {}", report::Play(e)));
            return status::REFUSED;
        }
    };
    let mut observer = o.knee.then(|| {
        let inputs = MuscleInputs {
            quadriceps: (!channels.is_empty()).then_some(0),
            hamstrings: (channels.len() > 1).then_some(1),
        };
        KneeSimulator::new(
            &KneeParams::<f32>::default(),
            &pattern,
            inputs,
            &SimConfig::default(),
        )
    });
    let mut knee = match &mut observer {
        Some(Ok(k)) => Some(k),
        Some(Err(e)) => {
            log.line(format_args!("x,knee observer refused: {}", report::Sim(e)));
            return status::REFUSED;
        }
        None => None,
    };
    log.line(format_args!(
        "i,channels {},end_us {},tick_us {}",
        channels.len(),
        dp.end.0,
        TICK_US
    ));
    let mut stage = LoggedStage::default();
    let mut events = EventQueue::default();
    let mut zeroed = false;
    let mut knee_steps: u64 = 0;
    if let Some(k) = &knee {
        log_knee(log, k);
    }
    let mut now: u64 = 0;
    while now < stim.end().0 {
        if o.panic_at_us.is_some_and(|t| now >= t) {
            panic!("panic requested at {now} µs");
        }
        // The host link's keep-alive, until it is starved.
        if o.starve_at_us.is_none_or(|t| now < t) {
            stim.supervisor().feed(now);
        }
        // The emergency stop input (a latching button; on a board, an interrupt).
        if o.estop_at_us.is_some_and(|t| now >= t) {
            stim.supervisor()
                .emergency_stop(now, &mut |e: &_| events.push(e));
        }
        // A re-arm request (refused, with an event, while the e-stop is latched).
        if o.rearm_at_us == Some(now) && stim.supervisor().rearm(now, &mut |e: &_| events.push(e)) {
            zeroed = false;
        }
        semihost::marker_begin();
        let enabled = stim.tick(now, TICK_US, &mut |p| stage.deliver(p), &mut |e: &_| {
            events.push(e)
        });
        semihost::marker_end();
        if !enabled && !zeroed {
            let why = if stim.supervisor_ref().emergency_stopped() {
                ZeroReason::EmergencyStop
            } else {
                ZeroReason::Watchdog
            };
            stage.zero(now, why);
            zeroed = true;
        }
        if let Some(k) = knee.as_mut() {
            semihost::marker_knee_begin();
            let stepped = k.step();
            semihost::marker_knee_end();
            match stepped {
                Ok(true) => {
                    knee_steps += 1;
                    if knee_steps % KNEE_LOG_EVERY == 0 {
                        log_knee(log, k);
                    }
                }
                Ok(false) => {}
                Err(e) => {
                    log.line(format_args!("w,knee observer stopped: {}", report::Sim(&e)));
                    knee = None;
                }
            }
        }
        stage.drain_into(log);
        events.drain_into(log);
        log.flush();
        now += u64::from(TICK_US);
    }
    let sup = stim.supervisor_ref();
    log.line(format_args!(
        "s,emitted {},outputs {}",
        sup.emitted(),
        if sup.outputs_enabled() {
            "enabled"
        } else {
            "disabled"
        }
    ));
    if sup.outputs_enabled() {
        status::PLAYED
    } else {
        status::OUTPUTS_DISABLED
    }
}

/// One knee observer line: time (µs), then the angle (rad), velocity (rad/s) and the two
/// muscle forces (N) as the bits of their f32 (exact, for comparison with the host).
fn log_knee(log: &mut Log, k: &KneeSimulator<'_, f32>) {
    let s = k.state();
    log.line(format_args!(
        "k,{},{:08x},{:08x},{:08x},{:08x}",
        k.time().0,
        s.theta.to_bits(),
        s.theta_dot.to_bits(),
        s.quadriceps.f_c.to_bits(),
        s.hamstrings.f_c.to_bits()
    ));
}

/// Reads (or takes the demo) and decodes the pattern into `out` (static memory, so no
/// 12 KiB pattern is built on the stack and moved): the file buffer lives in this frame
/// only, gone before the pattern plays.
#[inline(never)]
fn load(o: &Options<'_>, log: &mut Log, out: &mut DevicePattern) -> Result<(), u32> {
    let mut file = [0u8; MAX_FILE];
    let bytes: &[u8] = match o.pattern {
        Some(name) => match semihost::read_file(name, &mut file) {
            Ok(b) => b,
            Err(e) => {
                log.part(format_args!("x,"));
                log.bytes(name);
                log.line(format_args!(": {e}"));
                return Err(status::USAGE);
            }
        },
        None => DEMO,
    };
    device::decode_into(bytes, out).map_err(|e| {
        log.line(format_args!("x,pattern refused: {}", report::Decode(&e)));
        status::REFUSED
    })
}

fn run(log: &mut Log, pattern: &mut DevicePattern) -> u32 {
    let mut cmd = [0u8; 512];
    let cmdline = semihost::cmdline(&mut cmd).unwrap_or(&[]);
    let Some(o) = parse(cmdline, log) else {
        return status::USAGE;
    };
    match load(&o, log, pattern) {
        Ok(()) => play(pattern, &o, log),
        Err(code) => code,
    }
}

#[entry]
fn main() -> ! {
    // The pattern's storage (about 12 KiB, `bss`): cortex-m-rt hands `main` a
    // `&'static mut` to it, without `unsafe`.
    static mut PATTERN: DevicePattern = DevicePattern::new();
    let mut log = Log::new();
    let code = run(&mut log, PATTERN);
    log.line(format_args!(
        "m,stack_peak_bytes {}",
        semihost::stack_peak_bytes()
    ));
    log.line(format_args!("q,{code}"));
    log.flush();
    semihost::exit(code)
}

/// Drives every output to zero (a board: DAC at 0, switches open, by direct register
/// writes that need no state), reports, and halts with status 101.
#[panic_handler]
fn panic(info: &PanicInfo<'_>) -> ! {
    let mut log = Log::new();
    log.line(format_args!("z,,{}", ZeroReason::Panic.name()));
    log.line(format_args!("x,panic: {}", info.message()));
    log.line(format_args!("q,{}", status::PANIC));
    log.flush();
    semihost::exit(status::PANIC)
}
