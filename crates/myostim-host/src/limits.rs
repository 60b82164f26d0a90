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

use std::collections::BTreeMap;

use myostim_core::safety::{ChannelLimits, LimitError, Limits, MAX_CHANNELS};
use serde::{Deserialize, Serialize};

use crate::{Error, Result};

#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct DeviceFile {
    #[serde(skip_serializing_if = "Option::is_none")]
    channel_count: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    watchdog_timeout_ms: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    min_channel_gap_us: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    max_schedule_delay_us: Option<f64>,
}

#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
struct ChannelFile {
    #[serde(skip_serializing_if = "Option::is_none")]
    kind: Option<String>,
    #[serde(rename = "max_amplitude_mA", skip_serializing_if = "Option::is_none")]
    max_amplitude_ma: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    max_phase_width_us: Option<f64>,
    #[serde(rename = "min_frequency_Hz", skip_serializing_if = "Option::is_none")]
    min_frequency_hz: Option<f64>,
    #[serde(rename = "max_frequency_Hz", skip_serializing_if = "Option::is_none")]
    max_frequency_hz: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    min_interval_us: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    train_break_ms: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    max_train_s: Option<f64>,
    #[serde(
        rename = "max_charge_per_phase_uC",
        skip_serializing_if = "Option::is_none"
    )]
    max_charge_per_phase_uc: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    electrode_area_cm2: Option<f64>,
    #[serde(
        rename = "max_charge_density_uC_per_cm2",
        skip_serializing_if = "Option::is_none"
    )]
    max_charge_density_uc_per_cm2: Option<f64>,
    #[serde(
        rename = "max_amplitude_step_mA",
        skip_serializing_if = "Option::is_none"
    )]
    max_amplitude_step_ma: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    max_width_step_us: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    max_interphase_gap_us: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    max_on_time_per_s_ms: Option<f64>,
}

#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct LimitsFile {
    #[serde(default)]
    device: DeviceFile,
    #[serde(default)]
    channels: BTreeMap<String, ChannelFile>,
}

/// One key of a channel table: its file name, and the factor from the file's unit to
/// the core's integer unit, and the core's field name.
struct Key {
    file: &'static str,
    core: &'static str,
    scale: f64,
}

const CHANNEL_KEYS: [Key; 14] = [
    Key {
        file: "max_amplitude_mA",
        core: "max_amplitude_ua",
        scale: 1000.0,
    },
    Key {
        file: "max_phase_width_us",
        core: "max_phase_width_us",
        scale: 1.0,
    },
    Key {
        file: "min_frequency_Hz",
        core: "min_frequency_mhz",
        scale: 1000.0,
    },
    Key {
        file: "max_frequency_Hz",
        core: "max_frequency_mhz",
        scale: 1000.0,
    },
    Key {
        file: "min_interval_us",
        core: "min_interval_us",
        scale: 1.0,
    },
    Key {
        file: "train_break_ms",
        core: "train_break_us",
        scale: 1000.0,
    },
    Key {
        file: "max_train_s",
        core: "max_train_us",
        scale: 1.0e6,
    },
    Key {
        file: "max_charge_per_phase_uC",
        core: "max_charge_per_phase_nc",
        scale: 1000.0,
    },
    Key {
        file: "electrode_area_cm2",
        core: "electrode_area_mm2",
        scale: 100.0,
    },
    Key {
        file: "max_charge_density_uC_per_cm2",
        core: "max_charge_density_nc_per_cm2",
        scale: 1000.0,
    },
    Key {
        file: "max_amplitude_step_mA",
        core: "max_amplitude_step_ua",
        scale: 1000.0,
    },
    Key {
        file: "max_width_step_us",
        core: "max_width_step_us",
        scale: 1.0,
    },
    Key {
        file: "max_interphase_gap_us",
        core: "max_interphase_gap_us",
        scale: 1.0,
    },
    Key {
        file: "max_on_time_per_s_ms",
        core: "max_on_time_per_s_us",
        scale: 1000.0,
    },
];

const DEVICE_KEYS: [Key; 4] = [
    Key {
        file: "channel_count",
        core: "channel_count",
        scale: 1.0,
    },
    Key {
        file: "watchdog_timeout_ms",
        core: "watchdog_timeout_us",
        scale: 1000.0,
    },
    Key {
        file: "min_channel_gap_us",
        core: "min_channel_gap_us",
        scale: 1.0,
    },
    Key {
        file: "max_schedule_delay_us",
        core: "max_schedule_delay_us",
        scale: 1.0,
    },
];

fn value_error(message: String) -> Error {
    Error::LimitsValue {
        origin: None,
        message,
    }
}

/// The file's value `v` (in the key's unit) as the core's integer.
fn to_int(table: &str, key: &Key, v: f64) -> Result<u64> {
    let x = v * key.scale;
    if !x.is_finite() || !(0.0..=1.0e15).contains(&x) {
        return Err(value_error(format!(
            "{table}.{} = {v}: must be a finite number ≥ 0",
            key.file
        )));
    }
    Ok(x.round() as u64)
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

impl ChannelFile {
    fn values(&self) -> [Option<f64>; 14] {
        [
            self.max_amplitude_ma,
            self.max_phase_width_us,
            self.min_frequency_hz,
            self.max_frequency_hz,
            self.min_interval_us,
            self.train_break_ms,
            self.max_train_s,
            self.max_charge_per_phase_uc,
            self.electrode_area_cm2,
            self.max_charge_density_uc_per_cm2,
            self.max_amplitude_step_ma,
            self.max_width_step_us,
            self.max_interphase_gap_us,
            self.max_on_time_per_s_ms,
        ]
    }

    fn from_limits(c: &ChannelLimits) -> Self {
        let f = |x: u64, i: usize| Some(x as f64 / CHANNEL_KEYS[i].scale);
        ChannelFile {
            kind: None,
            max_amplitude_ma: f(c.max_amplitude_ua.into(), 0),
            max_phase_width_us: f(c.max_phase_width_us.into(), 1),
            min_frequency_hz: f(c.min_frequency_mhz.into(), 2),
            max_frequency_hz: f(c.max_frequency_mhz.into(), 3),
            min_interval_us: f(c.min_interval_us.into(), 4),
            train_break_ms: f(c.train_break_us.into(), 5),
            max_train_s: f(c.max_train_us, 6),
            max_charge_per_phase_uc: f(c.max_charge_per_phase_nc.into(), 7),
            electrode_area_cm2: f(c.electrode_area_mm2.into(), 8),
            max_charge_density_uc_per_cm2: f(c.max_charge_density_nc_per_cm2.into(), 9),
            max_amplitude_step_ma: f(c.max_amplitude_step_ua.into(), 10),
            max_width_step_us: f(c.max_width_step_us.into(), 11),
            max_interphase_gap_us: f(c.max_interphase_gap_us.into(), 12),
            max_on_time_per_s_ms: f(c.max_on_time_per_s_us.into(), 13),
        }
    }

    fn apply(&self, table: &str, base: ChannelLimits) -> Result<ChannelLimits> {
        let mut c = base;
        for (i, v) in self.values().iter().enumerate() {
            let Some(v) = *v else { continue };
            let key = &CHANNEL_KEYS[i];
            let n = to_int(table, key, v)?;
            let small = |n: u64| -> Result<u32> {
                u32::try_from(n)
                    .map_err(|_| value_error(format!("{table}.{} = {v}: too large", key.file)))
            };
            match i {
                0 => c.max_amplitude_ua = small(n)?,
                1 => c.max_phase_width_us = small(n)?,
                2 => c.min_frequency_mhz = small(n)?,
                3 => c.max_frequency_mhz = small(n)?,
                4 => c.min_interval_us = small(n)?,
                5 => c.train_break_us = small(n)?,
                6 => c.max_train_us = n,
                7 => c.max_charge_per_phase_nc = small(n)?,
                8 => c.electrode_area_mm2 = small(n)?,
                9 => c.max_charge_density_nc_per_cm2 = small(n)?,
                10 => c.max_amplitude_step_ua = small(n)?,
                11 => c.max_width_step_us = small(n)?,
                12 => c.max_interphase_gap_us = small(n)?,
                _ => c.max_on_time_per_s_us = small(n)?,
            }
        }
        Ok(c)
    }
}

/// Words for a core limit error in the file's terms (table, key, unit).
fn describe(e: &LimitError) -> String {
    let (table, keys): (String, &[Key]) = match e.channel {
        Some(c) => (format!("channels.{c}"), &CHANNEL_KEYS),
        None => ("device".into(), &DEVICE_KEYS),
    };
    match keys.iter().find(|k| k.core == e.field) {
        Some(k) => format!(
            "{table}.{} = {} is outside the allowed range [{}, {}]",
            k.file,
            e.value as f64 / k.scale,
            e.min as f64 / k.scale,
            e.max as f64 / k.scale
        ),
        None => e.to_string(),
    }
}

/// Parses and checks limits from TOML text.
pub fn from_toml(text: &str) -> Result<Limits> {
    let file: LimitsFile = toml::from_str(text).map_err(|e| Error::LimitsSyntax {
        origin: None,
        message: e.to_string().trim_end().to_string(),
    })?;
    let mut limits = Limits::default();
    let d = &file.device;
    let dev = [
        d.channel_count,
        d.watchdog_timeout_ms,
        d.min_channel_gap_us,
        d.max_schedule_delay_us,
    ];
    for (i, v) in dev.iter().enumerate() {
        let Some(v) = *v else { continue };
        let n = to_int("device", &DEVICE_KEYS[i], v)?;
        let big = || value_error(format!("device.{} = {v}: too large", DEVICE_KEYS[i].file));
        match i {
            0 => limits.channel_count = u8::try_from(n).map_err(|_| big())?,
            1 => limits.watchdog_timeout_us = u32::try_from(n).map_err(|_| big())?,
            2 => limits.min_channel_gap_us = u32::try_from(n).map_err(|_| big())?,
            _ => limits.max_schedule_delay_us = u32::try_from(n).map_err(|_| big())?,
        }
    }
    let default = match file.channels.get("default") {
        Some(c) => {
            let base = preset(c.kind.as_deref().unwrap_or("surface"), "channels.default")?;
            c.apply("channels.default", base)?
        }
        None => ChannelLimits::SURFACE,
    };
    limits.channels = [default; MAX_CHANNELS];
    for (name, c) in &file.channels {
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
        let base = match &c.kind {
            Some(k) => preset(k, &table)?,
            None => default,
        };
        limits.channels[idx] = c.apply(&table, base)?;
    }
    limits.check().map_err(|e| value_error(describe(&e)))?;
    Ok(limits)
}

/// The limits as TOML: `[device]`, the full `[channels.default]` (channel 0's values)
/// and a table for every channel that differs from it. `from_toml` reads it back
/// exactly.
pub fn to_toml(limits: &Limits) -> String {
    let mut channels = BTreeMap::new();
    let default = ChannelFile::from_limits(&limits.channels[0]);
    for (i, c) in limits.channels.iter().enumerate().skip(1) {
        let f = ChannelFile::from_limits(c);
        if f != default {
            channels.insert(i.to_string(), f);
        }
    }
    channels.insert("default".into(), default);
    let file = LimitsFile {
        device: DeviceFile {
            channel_count: Some(f64::from(limits.channel_count)),
            watchdog_timeout_ms: Some(f64::from(limits.watchdog_timeout_us) / 1000.0),
            min_channel_gap_us: Some(f64::from(limits.min_channel_gap_us)),
            max_schedule_delay_us: Some(f64::from(limits.max_schedule_delay_us)),
        },
        channels,
    };
    let body = toml::to_string_pretty(&file).unwrap_or_default();
    format!(
        "# myostim stimulation limits (see docs/SAFETY.md). Units are in the key names.\n\
         # Every key is optional; configuration can only lower the code's ceilings\n\
         # (420 µs per phase, 130 mA).\n\n{body}"
    )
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
            e.contains("max_amplitude_mA = 131") && e.contains("130]"),
            "{e}"
        );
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
}
