//! Random limits files for the property tests (`safety_properties.rs`): TOML text with
//! values at and around the ends of every range, and a reading of it checked against a
//! hand-written table of ranges and stricter sides, independent of the core's field
//! table.

use myostim_core::safety::{ChannelLimits, Limits, MAX_CHANNELS};
use proptest::prelude::*;
use proptest::test_runner::TestCaseError;

/// A limits-file key as this test knows it, written out independently of the core's
/// field table: scale (core units per file unit), whether the lower value is the
/// stricter, the range in core units, whether it is a count.
struct Key {
    key: &'static str,
    scale: f64,
    lower_is_stricter: bool,
    min: u64,
    max: u64,
    count: bool,
}

const fn key(key: &'static str, scale: f64, lower: bool, min: u64, max: u64) -> Key {
    Key {
        key,
        scale,
        lower_is_stricter: lower,
        min,
        max,
        count: false,
    }
}

const DEVICE_KEYS: [Key; 4] = [
    Key {
        key: "channel_count",
        scale: 1.0,
        lower_is_stricter: true,
        min: 1,
        max: 8,
        count: true,
    },
    key("watchdog_timeout_ms", 1e3, true, 1_000, 10_000_000),
    key("min_channel_gap_us", 1.0, false, 0, 10_000),
    key("max_schedule_delay_us", 1.0, true, 0, 20_000),
];

const CHANNEL_KEYS: [Key; 15] = [
    key("max_amplitude_mA", 1e3, true, 0, 130_000),
    key("max_phase_width_us", 1.0, true, 0, 420),
    key("min_frequency_Hz", 1e3, false, 1, 200_000),
    key("max_frequency_Hz", 1e3, true, 1, 200_000),
    key("min_interval_us", 1.0, false, 1_000, 1_000_000),
    key("train_break_ms", 1e3, false, 1_000, 60_000_000),
    key("ramp_break_ms", 1e3, true, 1_000, 60_000_000),
    key("max_train_s", 1e6, true, 1_000, 3_600_000_000),
    key("max_charge_per_phase_uC", 1e3, true, 0, 100_000),
    key("electrode_area_cm2", 1e2, true, 1, 1_000_000),
    key("max_charge_density_uC_per_cm2", 1e3, true, 0, 1_000_000),
    key("max_amplitude_step_mA", 1e3, true, 1, 130_000),
    key("max_width_step_us", 1.0, true, 1, 420),
    key("max_interphase_gap_us", 1.0, true, 0, 1_000),
    key("max_on_time_per_s_ms", 1e3, true, 0, 1_000_000),
];

/// How a value is drawn relative to the key's range (core units).
#[derive(Debug, Clone, Copy)]
enum Draw {
    /// Between two whole core units: n + f.
    Between(u64, f64),
    /// Exactly at the minimum or the maximum.
    AtMin,
    AtMax,
    /// Half a unit or a whole unit past the minimum or the maximum.
    PastMin(f64),
    PastMax(f64),
    /// A whole value in range.
    Whole(u64),
}

fn draw() -> impl Strategy<Value = Draw> {
    prop_oneof![
        4 => (any::<u64>(), 0.01f64..0.99).prop_map(|(n, f)| Draw::Between(n, f)),
        1 => Just(Draw::AtMin),
        1 => Just(Draw::AtMax),
        1 => prop_oneof![Just(0.5), Just(1.0)].prop_map(Draw::PastMin),
        1 => prop_oneof![Just(0.5), Just(1.0)].prop_map(Draw::PastMax),
        3 => any::<u64>().prop_map(Draw::Whole),
    ]
}

/// The value in the file's unit that `d` gives for `k`.
fn file_value(k: &Key, d: Draw) -> f64 {
    let span = k.max - k.min;
    let core = match d {
        Draw::Between(n, f) => (k.min + n % span.max(1)) as f64 + f,
        Draw::AtMin => k.min as f64,
        Draw::AtMax => k.max as f64,
        Draw::PastMin(x) => k.min as f64 - x,
        Draw::PastMax(x) => k.max as f64 + x,
        Draw::Whole(n) => (k.min + n % (span + 1)) as f64,
    };
    core / k.scale
}

/// What the host must make of `v` for `k`: the core value, rounded toward the stricter
/// side (a value within 1e-9 of a whole unit is that unit), or None if refused.
fn expected(k: &Key, v: f64) -> Option<u64> {
    if k.count && v.fract() != 0.0 {
        return None;
    }
    let y = v * k.scale;
    let r = y.round();
    let n = if (y - r).abs() <= 1e-9 * r.abs().max(1.0) {
        r
    } else if k.lower_is_stricter {
        y.floor()
    } else {
        y.ceil()
    };
    (n >= k.min as f64 && n <= k.max as f64).then_some(n as u64)
}

/// A random limits file: some device keys, a `[channels.default]` table with some
/// keys (and a preset), and maybe one channel's table. Returns the text and what was
/// written: (table, key index, value) with table None for `[device]`.
/// What a generated file wrote: (table, key index, value), the table `None` for
/// `[device]`, `Some(255)` for `[channels.default]`, else the channel.
pub type Written = Vec<(Option<u8>, usize, f64)>;

pub fn limits_file() -> impl Strategy<Value = (String, Written, bool)> {
    (
        prop::collection::vec((0usize..4, draw()), 0..3),
        prop::collection::vec((0usize..15, draw()), 0..5),
        prop::option::of((0u8..8, prop::collection::vec((0usize..15, draw()), 1..3))),
        any::<bool>(),
    )
        .prop_map(|(dev, def, chan, implanted)| {
            let mut text = String::from("[device]\n");
            let mut written = Vec::new();
            let mut seen = std::collections::HashSet::new();
            for (i, d) in dev {
                if seen.insert((None, i)) {
                    let v = file_value(&DEVICE_KEYS[i], d);
                    text += &format!("{} = {v:?}\n", DEVICE_KEYS[i].key);
                    written.push((None, i, v));
                }
            }
            text += "[channels.default]\n";
            if implanted {
                text += "kind = \"implanted\"\n";
            }
            for (i, d) in def {
                if seen.insert((Some(255), i)) {
                    let v = file_value(&CHANNEL_KEYS[i], d);
                    text += &format!("{} = {v:?}\n", CHANNEL_KEYS[i].key);
                    written.push((Some(255), i, v));
                }
            }
            if let Some((c, keys)) = chan {
                text += &format!("[channels.{c}]\n");
                for (i, d) in keys {
                    if seen.insert((Some(c), i)) {
                        let v = file_value(&CHANNEL_KEYS[i], d);
                        text += &format!("{} = {v:?}\n", CHANNEL_KEYS[i].key);
                        written.push((Some(c), i, v));
                    }
                }
            }
            (text, written, implanted)
        })
}

/// A channel's value of `CHANNEL_KEYS[i]`, in core units.
fn channel_value(c: &ChannelLimits, i: usize) -> u64 {
    let values = [
        u64::from(c.max_amplitude_ua),
        u64::from(c.max_phase_width_us),
        u64::from(c.min_frequency_mhz),
        u64::from(c.max_frequency_mhz),
        u64::from(c.min_interval_us),
        u64::from(c.train_break_us),
        u64::from(c.ramp_break_us),
        c.max_train_us,
        u64::from(c.max_charge_per_phase_nc),
        u64::from(c.electrode_area_mm2),
        u64::from(c.max_charge_density_nc_per_cm2),
        u64::from(c.max_amplitude_step_ua),
        u64::from(c.max_width_step_us),
        u64::from(c.max_interphase_gap_us),
        u64::from(c.max_on_time_per_s_us),
    ];
    values[i]
}

fn device_value(l: &Limits, i: usize) -> u64 {
    [
        u64::from(l.channel_count),
        u64::from(l.watchdog_timeout_us),
        u64::from(l.min_channel_gap_us),
        u64::from(l.max_schedule_delay_us),
    ][i]
}

/// Reads a generated file and checks the host's reading against the hand-written
/// table: every value converted toward its stricter side (never looser than written),
/// refused exactly when out of range, a fractional count, or breaking a range that
/// depends on another key. Returns the limits read, if any.
pub fn read_checked(
    text: &str,
    written: &[(Option<u8>, usize, f64)],
    implanted: bool,
) -> Result<Option<Limits>, TestCaseError> {
    let got = myostim_host::limits::from_toml(text);
    let mut ok = true;
    for &(_, i, v) in written.iter().filter(|w| w.0.is_none()) {
        ok &= expected(&DEVICE_KEYS[i], v).is_some();
    }
    // Resolve each channel as the file says: the preset, the default table's keys,
    // then the channel's own; a table that sets train_break_ms without ramp_break_ms
    // sets the ramp break to it.
    let preset = if implanted {
        ChannelLimits::IMPLANTED
    } else {
        ChannelLimits::SURFACE
    };
    let mut want = [[0u64; 15]; MAX_CHANNELS];
    for (c, w) in want.iter_mut().enumerate() {
        for (i, x) in w.iter_mut().enumerate() {
            *x = channel_value(&preset, i);
        }
        for table in [Some(255u8), Some(c as u8)] {
            let keys: Vec<_> = written.iter().filter(|x| x.0 == table).collect();
            let mut ramp = false;
            for &&(_, i, v) in &keys {
                match expected(&CHANNEL_KEYS[i], v) {
                    Some(n) => w[i] = n,
                    None => ok = false,
                }
                ramp |= i == 6;
            }
            if !ramp && keys.iter().any(|x| x.1 == 5) {
                w[6] = w[5];
            }
        }
        ok &= w[2] <= w[3] && w[6] <= w[5];
    }
    match got {
        Ok(l) => {
            check!(ok, "accepted, but should be refused:\n{text}\n{l:?}");
            for &(t, i, v) in written {
                let (got, k) = match t {
                    None => (device_value(&l, i), &DEVICE_KEYS[i]),
                    Some(c) => {
                        let ch = if c == 255 { 0 } else { c };
                        // A default key may be overridden by the channel's table.
                        if c == 255 && written.iter().any(|x| x.0 == Some(0) && x.1 == i) {
                            continue;
                        }
                        (
                            channel_value(&l.channels[usize::from(ch)], i),
                            &CHANNEL_KEYS[i],
                        )
                    }
                };
                let back = got as f64 / k.scale;
                let tol = 1e-9 * v.abs().max(1.0 / k.scale);
                check!(
                    if k.lower_is_stricter {
                        back <= v + tol
                    } else {
                        back >= v - tol
                    },
                    "{} = {v:?} read as {got} ({back}): looser than written\n{text}",
                    k.key
                );
                check!(
                    Some(got) == expected(k, v),
                    "{} = {v:?} read as {got}, expected {:?}\n{text}",
                    k.key,
                    expected(k, v)
                );
            }
            for (c, w) in want.iter().enumerate() {
                for (i, &x) in w.iter().enumerate() {
                    check!(
                        channel_value(&l.channels[c], i) == x,
                        "channel {c}: {} = {} read, {x} expected\n{text}",
                        CHANNEL_KEYS[i].key,
                        channel_value(&l.channels[c], i)
                    );
                }
            }
            Ok(Some(l))
        }
        Err(e) => {
            check!(!ok, "refused, but should be accepted: {e}\n{text}");
            let msg = e.to_string();
            check!(
                msg.contains(" = ") && (msg.contains("range") || msg.contains("whole")),
                "the message does not name the key, value and range: {msg}"
            );
            Ok(None)
        }
    }
}
