//! Stimulation limits as a TOML file (the core's [`Limits`] in friendlier units).
//!
//! ```toml
//! [device]
//! channel_count = 8
//! watchdog_timeout_ms = 1000.0
//! min_channel_gap_us = 100.0
//! max_schedule_delay_us = 2000.0
//!
//! [channels.default]        # every channel; `kind` picks a preset
//! kind = "surface"          # "surface" or "implanted"
//! max_amplitude_mA = 100.0
//!
//! [channels.2]              # channel 2 only (from its preset, or from `default`)
//! kind = "implanted"
//! max_amplitude_mA = 15.0
//! ```
//!
//! Every key is optional: a missing key keeps the preset's (or `default`'s) value.
//! Unknown keys, unknown channels and values outside their range are errors that name
//! the table, the key, the value and the range. Configuration can only lower the
//! code's ceilings (420 µs, 130 mA): a file asking more is refused, not clamped.

use myostim_core::safety::fields::{
    channel_field, device_field, Field, Stricter, CHANNEL_FIELDS, DEVICE_FIELDS,
};
use myostim_core::safety::{ChannelLimits, LimitError, Limits, MAX_CHANNELS};
use toml::{Table, Value};

use crate::{Error, Result};

fn value_error(message: String) -> Error {
    Error::LimitsValue {
        origin: None,
        message,
    }
}

/// A value as the file wrote it, for messages (`421`, `419.5`, `0.0005`, `NaN`).
fn written(v: &Value) -> String {
    match v {
        Value::Integer(i) => i.to_string(),
        Value::Float(x) => format!("{x:?}"),
        other => other.to_string(),
    }
}

/// `f`'s range in the file's unit, for messages: `[0, 420] µs`.
fn range<L>(f: &Field<L>, min: u64, max: u64) -> String {
    format!("[{}, {}] {}", f.to_file(min), f.to_file(max), f.unit)
        .trim_end()
        .to_string()
}

/// The file's value `v` of field `f` as the core's integer, converted toward the
/// stricter side (see [`myostim_core::safety::fields`]): a value on the lower side
/// rounds down, one on the higher side up. A value within 10⁻⁹ (relative) of a whole
/// core unit is that unit, so that decimal inputs such as `0.07` cm² (7 mm², which is
/// 7.000000000000001 in binary) do not move. Counts must be whole numbers; values
/// outside the field's range are refused with the range in the file's unit.
fn convert<L>(table: &str, f: &Field<L>, v: &Value) -> Result<u64> {
    let w = written(v);
    let x = match v {
        Value::Integer(i) => *i as f64,
        Value::Float(x) => *x,
        _ => {
            return Err(value_error(format!(
                "{table}.{} = {w}: expected a number ({})",
                f.key, f.doc
            )))
        }
    };
    if !x.is_finite() {
        return Err(value_error(format!(
            "{table}.{} = {w}: must be a finite number",
            f.key
        )));
    }
    if f.whole && x.fract() != 0.0 {
        return Err(value_error(format!(
            "{table}.{} = {w}: must be a whole number",
            f.key
        )));
    }
    let y = x * f64::from(f.scale);
    let r = y.round();
    let n = if (y - r).abs() <= 1e-9 * r.abs().max(1.0) {
        r
    } else {
        match f.stricter {
            Stricter::Lower => y.floor(),
            Stricter::Higher => y.ceil(),
        }
    };
    if n < f.min as f64 || n > f.max as f64 {
        return Err(value_error(format!(
            "{table}.{} = {w} is outside the allowed range {}",
            f.key,
            range(f, f.min, f.max)
        )));
    }
    Ok(n as u64)
}

/// The line (from 1) of `key` in table `table` of `text` (`device`, `channels.3`), for
/// messages: the first line `key = …` after the table's header `[table]`.
fn line_of(text: &str, table: &str, key: &str) -> Option<usize> {
    let mut current = String::new();
    for (i, line) in text.lines().enumerate() {
        let t = line.trim();
        if let Some(h) = t.strip_prefix('[') {
            current = h
                .split(']')
                .next()
                .unwrap_or("")
                .replace([' ', '"', '\''], "");
        } else if current == table {
            if let Some(rest) = t.strip_prefix(key) {
                if rest.trim_start().starts_with('=') {
                    return Some(i + 1);
                }
            }
        }
    }
    None
}

/// `e` with the line of `table`.`key` in `text` added, where it can be found.
fn at_line(e: Error, text: &str, table: &str, key: &str) -> Error {
    match (e, line_of(text, table, key)) {
        (Error::LimitsValue { origin, message }, Some(n)) => Error::LimitsValue {
            origin,
            message: format!("line {n}: {message}"),
        },
        (e, _) => e,
    }
}

fn preset(kind: &str, table: &str) -> Result<ChannelLimits> {
    match kind {
        "surface" => Ok(ChannelLimits::SURFACE),
        "implanted" => Ok(ChannelLimits::IMPLANTED),
        other => Err(value_error(format!(
            "{table}.kind = '{other}': expected 'surface' or 'implanted'"
        ))),
    }
}

fn sub_table<'a>(name: &str, v: &'a Value) -> Result<&'a Table> {
    v.as_table()
        .ok_or_else(|| value_error(format!("{name}: expected a table ([{name}])")))
}

fn unknown_key<L>(table: &str, key: &str, fields: &[Field<L>], extra: &[&str]) -> Error {
    let known: Vec<&str> = extra
        .iter()
        .copied()
        .chain(fields.iter().map(|f| f.key))
        .collect();
    value_error(format!(
        "{table}.{key}: unknown key; expected one of {}",
        known.join(", ")
    ))
}

/// Applies the keys of one `[channels.*]` table to `base`. A table that sets
/// `train_break_ms` without `ramp_break_ms` sets the ramp break to the same value.
fn apply_channel(text: &str, table: &str, t: &Table, base: ChannelLimits) -> Result<ChannelLimits> {
    let mut c = base;
    let mut ramp_given = false;
    for (key, v) in t {
        if key == "kind" {
            continue;
        }
        let Some(f) = CHANNEL_FIELDS.iter().find(|f| f.key == key) else {
            let e = unknown_key(table, key, &CHANNEL_FIELDS, &["kind"]);
            return Err(at_line(e, text, table, key));
        };
        let n = convert(table, f, v).map_err(|e| at_line(e, text, table, key))?;
        (f.set)(&mut c, n);
        ramp_given |= f.name == "ramp_break_us";
    }
    if !ramp_given && t.contains_key("train_break_ms") {
        c.ramp_break_us = c.train_break_us;
    }
    Ok(c)
}

fn kind_of<'a>(table: &str, t: &'a Table) -> Result<Option<&'a str>> {
    match t.get("kind") {
        None => Ok(None),
        Some(Value::String(k)) => Ok(Some(k)),
        Some(v) => Err(value_error(format!(
            "{table}.kind = {}: expected 'surface' or 'implanted'",
            written(v)
        ))),
    }
}

/// Words for a core limit error in the file's terms (table, key, unit); `table` names
/// the channel table the value came from (default: the channel's own).
fn describe(e: &LimitError, table: Option<&str>) -> String {
    let fallback = || e.to_string();
    match e.channel {
        Some(c) => {
            let table = table.map_or_else(|| format!("channels.{c}"), str::to_string);
            channel_field(e.field).map_or_else(fallback, |f| {
                format!(
                    "{table}.{} = {} is outside the allowed range {}",
                    f.key,
                    f.to_file(e.value),
                    range(f, e.min, e.max)
                )
            })
        }
        None => device_field(e.field).map_or_else(fallback, |f| {
            format!(
                "device.{} = {} is outside the allowed range {}",
                f.key,
                f.to_file(e.value),
                range(f, e.min, e.max)
            )
        }),
    }
}

/// Parses and checks limits from TOML text.
///
/// Every key is converted toward its stricter side (see [`convert`]); the whole set is
/// then checked by [`Limits::check`], which adds the ranges that depend on another key
/// (a minimum frequency at most the maximum, a ramp break at most the train break).
pub fn from_toml(text: &str) -> Result<Limits> {
    let file: Table = text
        .parse()
        .map_err(|e: toml::de::Error| Error::LimitsSyntax {
            origin: None,
            message: e.to_string().trim_end().to_string(),
        })?;
    let mut limits = Limits::default();
    let mut channels: Option<&Table> = None;
    for (name, v) in &file {
        match name.as_str() {
            "device" => {
                for (key, v) in sub_table("device", v)? {
                    let Some(f) = DEVICE_FIELDS.iter().find(|f| f.key == key) else {
                        let e = unknown_key("device", key, &DEVICE_FIELDS, &[]);
                        return Err(at_line(e, text, "device", key));
                    };
                    let n = convert("device", f, v).map_err(|e| at_line(e, text, "device", key))?;
                    (f.set)(&mut limits, n);
                }
            }
            "channels" => channels = Some(sub_table("channels", v)?),
            other => {
                return Err(value_error(format!(
                    "[{other}]: unknown table; expected [device] or [channels.*]"
                )))
            }
        }
    }
    // The device values first, then each table as written, so that an error names the
    // table its value came from (`channels.default`, not the channel it reached).
    let probe = |channel: ChannelLimits, table: Option<&str>| -> Result<()> {
        Limits {
            channels: [channel; MAX_CHANNELS],
            ..limits
        }
        .check()
        .map_err(|e| value_error(describe(&e, table)))
    };
    probe(ChannelLimits::SURFACE, None)?;
    let empty = Table::new();
    let channels = channels.unwrap_or(&empty);
    let default = match channels.get("default") {
        Some(v) => {
            let t = sub_table("channels.default", v)?;
            let kind = kind_of("channels.default", t)?.unwrap_or("surface");
            let base = preset(kind, "channels.default")?;
            let d = apply_channel(text, "channels.default", t, base)?;
            probe(d, Some("channels.default"))?;
            d
        }
        None => ChannelLimits::SURFACE,
    };
    limits.channels = [default; MAX_CHANNELS];
    for (name, v) in channels {
        if name == "default" {
            continue;
        }
        let table = format!("channels.{name}");
        let idx: usize = name
            .parse()
            .ok()
            .filter(|&i: &usize| i < MAX_CHANNELS)
            .ok_or_else(|| {
                value_error(format!(
                    "[{table}]: expected 'default' or a channel number 0–{}",
                    MAX_CHANNELS - 1
                ))
            })?;
        let t = sub_table(&table, v)?;
        let base = match kind_of(&table, t)? {
            Some(k) => preset(k, &table)?,
            None => default,
        };
        let resolved = apply_channel(text, &table, t, base)?;
        probe(resolved, Some(&table))?;
        limits.channels[idx] = resolved;
    }
    limits
        .check()
        .map_err(|e| value_error(describe(&e, None)))?;
    Ok(limits)
}

/// A field's value in the file: a whole number for a count, else a float.
fn file_value<L>(f: &Field<L>, x: u64) -> Value {
    if f.whole {
        Value::Integer(i64::try_from(x).unwrap_or(i64::MAX))
    } else {
        Value::Float(f.to_file(x))
    }
}

fn channel_table(c: &ChannelLimits) -> Table {
    CHANNEL_FIELDS
        .iter()
        .map(|f| (f.key.to_string(), file_value(f, (f.get)(c))))
        .collect()
}

/// The limits as TOML: `[device]`, the full `[channels.default]` (channel 0's values)
/// and a table for every channel that differs from it. `from_toml` reads it back
/// exactly (every core value is a whole number of core units, which the file's unit
/// represents exactly enough to round back to it).
pub fn to_toml(limits: &Limits) -> String {
    let device: Table = DEVICE_FIELDS
        .iter()
        .map(|f| (f.key.to_string(), file_value(f, (f.get)(limits))))
        .collect();
    let mut channels = Table::new();
    let default = channel_table(&limits.channels[0]);
    channels.insert("default".into(), Value::Table(default.clone()));
    for (i, c) in limits.channels.iter().enumerate().skip(1) {
        let t = channel_table(c);
        if t != default {
            channels.insert(i.to_string(), Value::Table(t));
        }
    }
    let mut file = Table::new();
    file.insert("device".into(), Value::Table(device));
    file.insert("channels".into(), Value::Table(channels));
    format!(
        "# myostim stimulation limits (see docs/SAFETY.md). Units are in the key names.\n\
         # Every key is optional; configuration can only lower the code's ceilings\n\
         # (420 µs per phase, 130 mA).\n\n{file}"
    )
}

/// The channel presets a limits file's `kind` (and [`preset_limits`]) can name.
pub const PRESETS: [&str; 2] = ["surface", "implanted"];

/// The default limits with every channel set to one preset (`"surface"` gives
/// [`Limits::default`]).
pub fn preset_limits(kind: &str) -> Result<Limits> {
    let channel = match kind {
        "surface" => ChannelLimits::SURFACE,
        "implanted" => ChannelLimits::IMPLANTED,
        other => {
            return Err(value_error(format!(
                "preset '{other}': expected {}",
                PRESETS.map(|p| format!("'{p}'")).join(" or ")
            )))
        }
    };
    Ok(Limits {
        channels: [channel; MAX_CHANNELS],
        ..Limits::default()
    })
}

/// One channel's limits as (file key, value in the key's unit), in file order:
/// `max_amplitude_mA`, `max_phase_width_us`, … (the `[channels.*]` keys).
pub fn channel_values(c: &ChannelLimits) -> Vec<(&'static str, f64)> {
    CHANNEL_FIELDS
        .iter()
        .map(|f| (f.key, f.to_file((f.get)(c))))
        .collect()
}

/// The device-wide limits as (file key, value in the key's unit): `channel_count`,
/// `watchdog_timeout_ms`, `min_channel_gap_us`, `max_schedule_delay_us`.
pub fn device_values(l: &Limits) -> Vec<(&'static str, f64)> {
    DEVICE_FIELDS
        .iter()
        .map(|f| (f.key, f.to_file((f.get)(l))))
        .collect()
}

/// Loads limits: `None` gives the defaults (surface electrodes).
pub fn load(path: Option<&std::path::Path>) -> Result<Limits> {
    match path {
        None => Ok(Limits::default()),
        Some(p) => {
            let text = crate::io::read_text(p)?;
            from_toml(&text).map_err(|e| e.with_origin(p))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_round_trip() {
        let l = Limits::default();
        assert_eq!(from_toml(&to_toml(&l)).unwrap(), l);
        assert_eq!(from_toml("").unwrap(), l);
    }

    #[test]
    fn presets_and_overrides() {
        let l = from_toml(
            "[channels.default]\nmax_amplitude_mA = 60\n[channels.2]\nkind = \"implanted\"\nmax_amplitude_mA = 15.5\n",
        )
        .unwrap();
        assert_eq!(l.channels[0].max_amplitude_ua, 60_000);
        assert_eq!(l.channels[7].max_amplitude_ua, 60_000);
        assert_eq!(l.channels[2].max_amplitude_ua, 15_500);
        assert_eq!(
            l.channels[2].max_charge_per_phase_nc,
            ChannelLimits::IMPLANTED.max_charge_per_phase_nc
        );
        let back = from_toml(&to_toml(&l)).unwrap();
        assert_eq!(back, l);
    }

    #[test]
    fn presets_and_values_in_file_units() {
        assert_eq!(preset_limits("surface").unwrap(), Limits::default());
        let l = preset_limits("implanted").unwrap();
        assert!(l.channels.iter().all(|c| *c == ChannelLimits::IMPLANTED));
        assert_eq!(
            l,
            from_toml("[channels.default]\nkind = \"implanted\"\n").unwrap()
        );
        let e = preset_limits("magic").unwrap_err().to_string();
        assert!(e.contains("'magic'") && e.contains("'implanted'"), "{e}");
        let v = channel_values(&ChannelLimits::SURFACE);
        assert_eq!(v.len(), CHANNEL_FIELDS.len());
        assert_eq!(v[0], ("max_amplitude_mA", 100.0));
        assert!(v.contains(&("max_charge_per_phase_uC", 42.0)));
        assert!(v.contains(&("electrode_area_cm2", 25.0)));
        let d = device_values(&Limits::default());
        assert_eq!(
            d[0],
            ("channel_count", f64::from(Limits::default().channel_count))
        );
        assert_eq!(
            d[1],
            (
                "watchdog_timeout_ms",
                f64::from(Limits::default().watchdog_timeout_us) / 1000.0
            )
        );
    }

    #[test]
    fn errors_name_table_key_value_and_range() {
        let e = from_toml("[channels.3]\nmax_phase_width_us = 421\n")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("channels.3.max_phase_width_us = 421") && e.contains("[0, 420]"),
            "{e}"
        );
        let e = from_toml("[channels.default]\nmax_amplitude_mA = 131\n")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("channels.default.max_amplitude_mA = 131") && e.contains("130]"),
            "{e}"
        );
        // A channel that inherits a bad default names the default, where it was written;
        // a value inherited from a preset is fine until the channel's own key breaks it.
        let e = from_toml(
            "[channels.default]\nmax_width_step_us = 0\n[channels.4]\nmax_amplitude_mA = 10\n",
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("channels.default.max_width_step_us = 0"), "{e}");
        let e = from_toml(
            "[channels.default]\nkind = \"implanted\"\n[channels.4]\nmax_amplitude_step_mA = 0\n",
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("channels.4.max_amplitude_step_mA = 0"), "{e}");
        let e = from_toml("[device]\nwatchdog_timeout_ms = 0.5\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("device.watchdog_timeout_ms = 0.5"), "{e}");
        let e = from_toml("[channels.0]\nmax_amplitude_mA = nan\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("max_amplitude_mA = NaN"), "{e}");
        let e = from_toml("[channels.9]\n").unwrap_err().to_string();
        assert!(e.contains("channels.9"), "{e}");
        let e = from_toml("[device]\nwatchdog = 3\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("watchdog"), "{e}");
        let e = from_toml("[channels.1]\nkind = \"magic\"\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("magic"), "{e}");
    }

    fn one(key: &str, value: &str) -> Result<Limits> {
        from_toml(&format!("[channels.default]\n{key} = {value}\n"))
    }

    #[test]
    fn values_convert_toward_the_stricter_side() {
        // Maxima round down, minima and the train break up: never looser than written.
        let c = |key, value| one(key, value).unwrap().channels[3];
        assert_eq!(c("max_phase_width_us", "419.5").max_phase_width_us, 419);
        assert_eq!(c("max_width_step_us", "323.8").max_width_step_us, 323);
        assert_eq!(c("min_interval_us", "6383.1").min_interval_us, 6384);
        assert_eq!(c("max_amplitude_mA", "99.9999").max_amplitude_ua, 99_999);
        assert_eq!(c("min_frequency_Hz", "1.0001").min_frequency_mhz, 1_001);
        assert_eq!(c("train_break_ms", "1.0001").train_break_us, 1_001);
        assert_eq!(c("ramp_break_ms", "999.9999").ramp_break_us, 999_999);
        // Decimal inputs that binary floats cannot hold exactly do not move.
        assert_eq!(c("electrode_area_cm2", "0.07").electrode_area_mm2, 7);
        assert_eq!(c("max_amplitude_mA", "0.1").max_amplitude_ua, 100);
        // The area rounds down (a smaller area is a higher density): 0.015 cm² is 1 mm²,
        // so 30 µC/cm² allows 0.3 µC per phase, not the 0.6 µC of 2 mm².
        let l = from_toml(
            "[channels.default]\nkind = \"implanted\"\nelectrode_area_cm2 = 0.015\n\
             max_charge_density_uC_per_cm2 = 30\n",
        )
        .unwrap();
        assert_eq!(l.channels[0].electrode_area_mm2, 1);
        assert_eq!(l.channels[0].max_charge_pc(), 300_000);
        let d = from_toml("[device]\nwatchdog_timeout_ms = 1.0005\nmin_channel_gap_us = 0.2\n")
            .unwrap();
        assert_eq!(d.watchdog_timeout_us, 1_000);
        assert_eq!(d.min_channel_gap_us, 1);
    }

    #[test]
    fn unrepresentable_values_and_fractional_counts_are_refused_as_written() {
        for (value, quoted) in [("0.005", "0.005"), ("0.0005", "0.0005")] {
            let e = one("electrode_area_cm2", value).unwrap_err().to_string();
            assert!(
                e.contains(&format!("electrode_area_cm2 = {quoted} is outside"))
                    && e.contains("[0.01, 10000] cm²"),
                "{e}"
            );
        }
        let e = from_toml("[device]\nchannel_count = 1.5\n")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("channel_count = 1.5: must be a whole number"),
            "{e}"
        );
        assert_eq!(
            from_toml("[device]\nchannel_count = 2.0\n")
                .unwrap()
                .channel_count,
            2
        );
        // A maximum just above the ceiling rounds down onto it (stricter than written);
        // one a whole unit above is refused.
        assert_eq!(
            one("max_phase_width_us", "420.5").unwrap().channels[0].max_phase_width_us,
            420
        );
        let e = one("max_phase_width_us", "421").unwrap_err().to_string();
        assert!(
            e.contains("= 421 is outside") && e.contains("[0, 420] µs"),
            "{e}"
        );
        let e = one("max_amplitude_mA", "-1").unwrap_err().to_string();
        assert!(e.contains("max_amplitude_mA = -1 is outside"), "{e}");
        let e = one("max_amplitude_mA", "\"10\"").unwrap_err().to_string();
        assert!(e.contains("expected a number"), "{e}");
        let e = one("max_train", "3").unwrap_err().to_string();
        assert!(
            e.contains("line 2: channels.default.max_train: unknown key"),
            "{e}"
        );
        assert!(e.contains("max_train_s"), "{e}");
        let e =
            from_toml("[device]\n\n[channels.4]\nkind = \"implanted\"\nmax_width_step_us = 0\n")
                .unwrap_err()
                .to_string();
        assert!(
            e.contains("line 5: channels.4.max_width_step_us = 0 is outside"),
            "{e}"
        );
    }

    #[test]
    fn the_ramp_break_follows_the_train_break_unless_given_and_stays_within_it() {
        let l = one("train_break_ms", "500").unwrap();
        assert_eq!(l.channels[0].ramp_break_us, 500_000);
        let l =
            from_toml("[channels.default]\ntrain_break_ms = 3000\nramp_break_ms = 200\n").unwrap();
        assert_eq!(
            (l.channels[0].train_break_us, l.channels[0].ramp_break_us),
            (3_000_000, 200_000)
        );
        let e = one("ramp_break_ms", "1500").unwrap_err().to_string();
        assert!(
            e.contains("channels.default.ramp_break_ms = 1500 is outside")
                && e.contains("[1, 1000] ms"),
            "{e}"
        );
        assert_eq!(from_toml(&to_toml(&l)).unwrap(), l);
    }
}
