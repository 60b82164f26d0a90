//! The one table of limit fields: for every value of [`Limits`] and [`ChannelLimits`],
//! its name, the key and unit of the limits file, the scale between the two, its
//! allowed range, and which of two values is the stricter one.
//!
//! Everything that handles limits field by field iterates these tables: the core's
//! [`Limits::check`] and [`Limits::tighten`], the host's TOML reader and writer, the
//! `myostim limits show` listing and the Python layer. No index and no key is written
//! twice.
//!
//! ## The stricter side, and conversion toward it
//!
//! [`Stricter`] says which of two values of a field is the safer one. Tightening keeps
//! that value, and a value written in the file's unit converts to the core's integer by
//! rounding toward it: a value on the lower side rounds down (a maximum, the electrode
//! area, the ramp break), one on the higher side rounds up (a minimum, the train break).
//! So a converted limit is never looser than the one written.

use super::limits::{ChannelLimits, Limits, CURRENT_CEILING_UA, MAX_CHANNELS, WIDTH_CEILING_US};

/// Which of two values of a field is the stricter (safer) one.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stricter {
    /// The smaller value (a maximum, a timeout, an electrode area).
    Lower,
    /// The larger value (a minimum, the train break).
    Higher,
}

impl Stricter {
    /// The stricter of `a` and `b`.
    pub fn pick(self, a: u64, b: u64) -> u64 {
        match self {
            Stricter::Lower => a.min(b),
            Stricter::Higher => a.max(b),
        }
    }
}

/// One field of `L` ([`Limits`] for the device-wide values, [`ChannelLimits`] for a
/// channel's).
#[derive(Debug)]
pub struct Field<L: 'static> {
    /// The core's name of the field, with its integer unit (`max_phase_width_us`).
    pub name: &'static str,
    /// The limits file's key, with the file's unit (`max_amplitude_mA`).
    pub key: &'static str,
    /// The file's unit, for messages (`mA`, `cm²`, …; "" for a count).
    pub unit: &'static str,
    /// Core units per file unit (1000 µA per mA, 100 mm² per cm², …).
    pub scale: u32,
    /// Which of two values is the stricter one: tightening keeps it, conversion from
    /// the file rounds toward it.
    pub stricter: Stricter,
    /// A count: the file's value must be a whole number.
    pub whole: bool,
    /// The smallest allowed value (core unit).
    pub min: u64,
    /// The largest allowed value (core unit); for some fields another field lowers it
    /// (see [`Limits::check`]).
    pub max: u64,
    /// Reads the field.
    pub get: fn(&L) -> u64,
    /// Writes the field; only called with values within `[min, max]`, which fit.
    pub set: fn(&mut L, u64),
    /// What the field means (one line, with the file's unit).
    pub doc: &'static str,
}

impl<L> Field<L> {
    /// `x` (core unit) in the file's unit.
    pub fn to_file(&self, x: u64) -> f64 {
        x as f64 / f64::from(self.scale)
    }
}

macro_rules! field {
    ($ty:ty, $name:ident, $key:literal, $unit:literal, $scale:expr, $stricter:ident,
     $whole:literal, $min:expr, $max:expr, $doc:literal) => {
        Field::<$ty> {
            name: stringify!($name),
            key: $key,
            unit: $unit,
            scale: $scale,
            stricter: Stricter::$stricter,
            whole: $whole,
            min: $min,
            max: $max,
            get: |l| u64::from(l.$name),
            set: |l, x| l.$name = x.try_into().unwrap_or(l.$name),
            doc: $doc,
        }
    };
}

/// The device-wide fields of [`Limits`], in file order.
pub const DEVICE_FIELDS: [Field<Limits>; 4] = [
    field!(
        Limits,
        channel_count,
        "channel_count",
        "",
        1,
        Lower,
        true,
        1,
        MAX_CHANNELS as u64,
        "How many channels are in use (channels 0 to channel_count − 1)."
    ),
    field!(
        Limits,
        watchdog_timeout_us,
        "watchdog_timeout_ms",
        "ms",
        1000,
        Lower,
        false,
        1_000,
        10_000_000,
        "Outputs stop when the supervisor is not fed for this long (ms)."
    ),
    field!(
        Limits,
        min_channel_gap_us,
        "min_channel_gap_us",
        "µs",
        1,
        Higher,
        false,
        0,
        10_000,
        "Smallest gap between pulses of different channels on the output stage (µs)."
    ),
    field!(
        Limits,
        max_schedule_delay_us,
        "max_schedule_delay_us",
        "µs",
        1,
        Lower,
        false,
        0,
        20_000,
        "The most the scheduler may delay a pulse to keep channels apart (µs)."
    ),
];

/// The fields of [`ChannelLimits`], in file order.
pub const CHANNEL_FIELDS: [Field<ChannelLimits>; 15] = [
    field!(
        ChannelLimits,
        max_amplitude_ua,
        "max_amplitude_mA",
        "mA",
        1000,
        Lower,
        false,
        0,
        CURRENT_CEILING_UA as u64,
        "Largest amplitude (mA); at most the device's 130 mA."
    ),
    field!(
        ChannelLimits,
        max_phase_width_us,
        "max_phase_width_us",
        "µs",
        1,
        Lower,
        false,
        0,
        WIDTH_CEILING_US as u64,
        "Largest phase width (µs); at most the code's 420 µs."
    ),
    field!(
        ChannelLimits,
        min_frequency_mhz,
        "min_frequency_Hz",
        "Hz",
        1000,
        Higher,
        false,
        1,
        200_000,
        "Lowest frequency a pattern sample may ask for (Hz); at most max_frequency_Hz."
    ),
    field!(
        ChannelLimits,
        max_frequency_mhz,
        "max_frequency_Hz",
        "Hz",
        1000,
        Lower,
        false,
        1,
        200_000,
        "Highest frequency a pattern sample may ask for (Hz)."
    ),
    field!(
        ChannelLimits,
        min_interval_us,
        "min_interval_us",
        "µs",
        1,
        Higher,
        false,
        1_000,
        1_000_000,
        "Shortest time between two pulses of the channel (µs)."
    ),
    field!(
        ChannelLimits,
        train_break_us,
        "train_break_ms",
        "ms",
        1000,
        Higher,
        false,
        1_000,
        60_000_000,
        "A pause longer than this ends a train: the train length starts again (ms)."
    ),
    field!(
        ChannelLimits,
        ramp_break_us,
        "ramp_break_ms",
        "ms",
        1000,
        Lower,
        false,
        1_000,
        60_000_000,
        "A pause longer than this restarts the ramp from zero (ms); at most train_break_ms."
    ),
    field!(
        ChannelLimits,
        max_train_us,
        "max_train_s",
        "s",
        1_000_000,
        Lower,
        false,
        1_000,
        3_600_000_000,
        "Longest continuous train (s)."
    ),
    field!(
        ChannelLimits,
        max_charge_per_phase_nc,
        "max_charge_per_phase_uC",
        "µC",
        1000,
        Lower,
        false,
        0,
        100_000,
        "Largest charge per phase (µC)."
    ),
    field!(
        ChannelLimits,
        electrode_area_mm2,
        "electrode_area_cm2",
        "cm²",
        100,
        Lower,
        false,
        1,
        1_000_000,
        "Electrode area for the charge-density limit (cm²); a smaller area is stricter."
    ),
    field!(
        ChannelLimits,
        max_charge_density_nc_per_cm2,
        "max_charge_density_uC_per_cm2",
        "µC/cm²",
        1000,
        Lower,
        false,
        0,
        1_000_000,
        "Largest charge density per phase (µC/cm²)."
    ),
    field!(
        ChannelLimits,
        max_amplitude_step_ua,
        "max_amplitude_step_mA",
        "mA",
        1000,
        Lower,
        false,
        1,
        CURRENT_CEILING_UA as u64,
        "Largest amplitude change from one pulse to the next (mA)."
    ),
    field!(
        ChannelLimits,
        max_width_step_us,
        "max_width_step_us",
        "µs",
        1,
        Lower,
        false,
        1,
        WIDTH_CEILING_US as u64,
        "Largest width change from one pulse to the next (µs)."
    ),
    field!(
        ChannelLimits,
        max_interphase_gap_us,
        "max_interphase_gap_us",
        "µs",
        1,
        Lower,
        false,
        0,
        1_000,
        "Largest interphase gap (µs)."
    ),
    field!(
        ChannelLimits,
        max_on_time_per_s_us,
        "max_on_time_per_s_ms",
        "ms",
        1000,
        Lower,
        false,
        0,
        1_000_000,
        "Largest stimulation on-time (both phases of every pulse) in any second (ms)."
    ),
];

/// The field of a channel named `name` (the core's name), if any.
pub fn channel_field(name: &str) -> Option<&'static Field<ChannelLimits>> {
    CHANNEL_FIELDS.iter().find(|f| f.name == name)
}

/// The device-wide field named `name` (the core's name), if any.
pub fn device_field(name: &str) -> Option<&'static Field<Limits>> {
    DEVICE_FIELDS.iter().find(|f| f.name == name)
}

/// The upper bound of `field` in `c` once the other fields are known: a minimum
/// frequency at most the maximum, a ramp break at most the train break.
pub fn channel_max(field: &Field<ChannelLimits>, c: &ChannelLimits) -> u64 {
    match field.name {
        "min_frequency_mhz" => field.max.min(u64::from(c.max_frequency_mhz)),
        "ramp_break_us" => field.max.min(u64::from(c.train_break_us)),
        _ => field.max,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_field_reads_and_writes_its_own_value() {
        // Each setter writes the field its getter reads, and only it: a mismatched
        // table entry (a getter of one field, a setter of another) fails here.
        for (i, f) in CHANNEL_FIELDS.iter().enumerate() {
            let mut c = ChannelLimits::SURFACE;
            let v = (f.get)(&c);
            let new = if v == f.min { f.min + 1 } else { f.min };
            (f.set)(&mut c, new);
            assert_eq!((f.get)(&c), new, "{}", f.name);
            for (j, g) in CHANNEL_FIELDS.iter().enumerate() {
                if i != j {
                    assert_eq!((g.get)(&c), (g.get)(&ChannelLimits::SURFACE), "{}", g.name);
                }
            }
        }
        for (i, f) in DEVICE_FIELDS.iter().enumerate() {
            let mut l = Limits::default();
            let v = (f.get)(&l);
            let new = if v == f.min { f.min + 1 } else { f.min };
            (f.set)(&mut l, new);
            assert_eq!((f.get)(&l), new, "{}", f.name);
            for (j, g) in DEVICE_FIELDS.iter().enumerate() {
                if i != j {
                    assert_eq!((g.get)(&l), (g.get)(&Limits::default()), "{}", g.name);
                }
            }
        }
    }

    #[test]
    fn names_and_keys_are_unique() {
        let names: [&str; 19] = core::array::from_fn(|i| {
            if i < 4 {
                DEVICE_FIELDS[i].key
            } else {
                CHANNEL_FIELDS[i - 4].key
            }
        });
        for (i, a) in names.iter().enumerate() {
            assert!(!names[i + 1..].contains(a), "{a} twice");
        }
    }

    #[test]
    fn every_maximum_fits_its_field() {
        let mut c = ChannelLimits::SURFACE;
        for f in &CHANNEL_FIELDS {
            (f.set)(&mut c, f.max);
            assert_eq!((f.get)(&c), f.max, "{}", f.name);
        }
        let mut l = Limits::default();
        for f in &DEVICE_FIELDS {
            (f.set)(&mut l, f.max);
            assert_eq!((f.get)(&l), f.max, "{}", f.name);
        }
    }
}
