//! A whole identification protocol: its trials in memory, the folder layout on disk,
//! and the simulation of every trial from a known model (to check a pipeline, and as
//! the tests' data).
//!
//! Folder layout (one CSV file per trial; see `docs/identification.md`):
//!
//! | file | step | columns |
//! |---|---|---|
//! | `geometry.csv` (optional) | (a) | `knee_flexion_deg, quadriceps_length_m` |
//! | `passive_static.csv` | (b) | `knee_flexion_deg, holding_torque_N_m` |
//! | `pendulum.csv` | (b) | `t_s, knee_flexion_deg` |
//! | `force_length.csv` | (c) | `knee_flexion_deg, pulse_width_us, frequency_Hz, active_torque_N_m` |
//! | `recruitment.csv` | (d) | same as `force_length.csv` |
//! | `dynamic.csv` | (e) | `t_s, knee_flexion_deg, pulse_width_us, frequency_Hz[, amplitude_mA]` |
//! | `dynamic_repeat.csv` (optional) | (f) | same as `dynamic.csv`, a later session |

use std::path::Path;

use myostim_core::knee::KneeParams;

use super::data::{check_column, Table};
use super::sim::{isometric_plateau, knee_angles, pattern_from_columns};
use crate::bounds::Interval;
use crate::{Error, Result};

/// File names of the protocol folder.
pub mod files {
    /// (a) angle/length pairs.
    pub const GEOMETRY: &str = "geometry.csv";
    /// (b) static torques of the relaxed leg.
    pub const PASSIVE_STATIC: &str = "passive_static.csv";
    /// (b) free pendulum drop.
    pub const PENDULUM: &str = "pendulum.csv";
    /// (c) isometric torques at several angles, one stimulation level.
    pub const FORCE_LENGTH: &str = "force_length.csv";
    /// (d) isometric torques at several pulse widths, one angle.
    pub const RECRUITMENT: &str = "recruitment.csv";
    /// (e) the dynamic trial.
    pub const DYNAMIC: &str = "dynamic.csv";
    /// (f) the same stimulation in a later session.
    pub const DYNAMIC_REPEAT: &str = "dynamic_repeat.csv";
    /// Every trial's file.
    pub const ALL: [&str; 7] = [
        GEOMETRY,
        PASSIVE_STATIC,
        PENDULUM,
        FORCE_LENGTH,
        RECRUITMENT,
        DYNAMIC,
        DYNAMIC_REPEAT,
    ];
}

/// (a) Quadriceps muscle-tendon length at knee angles.
#[derive(Debug, Clone, PartialEq)]
pub struct GeometryTrial {
    /// Knee flexion (degrees).
    pub angle_deg: Vec<f64>,
    /// Quadriceps MTU length (m).
    pub length_m: Vec<f64>,
}

/// (b) Static torques of the relaxed leg held at angles.
#[derive(Debug, Clone, PartialEq)]
pub struct StaticTrial {
    /// Knee flexion (degrees).
    pub angle_deg: Vec<f64>,
    /// Extension torque the dynamometer applies to hold the relaxed leg (N·m).
    pub torque_n_m: Vec<f64>,
}

/// A knee-angle time series (pendulum drop, or dynamic trial with its stimulation).
#[derive(Debug, Clone, PartialEq)]
pub struct AngleTrial {
    /// Time (s), starting at 0.
    pub t_s: Vec<f64>,
    /// Knee flexion (degrees).
    pub angle_deg: Vec<f64>,
    /// Quadriceps pulse width in force from this sample (µs); all 0 for the pendulum.
    pub pulse_width_us: Vec<f64>,
    /// Stimulation frequency in force from this sample (Hz).
    pub frequency_hz: Vec<f64>,
    /// Stimulation amplitude in force from this sample (mA). It does not enter the
    /// model (recruitment is by pulse width); 0 means no pulses.
    pub amplitude_ma: Vec<f64>,
}

/// Isometric contractions: one row per contraction, its plateau torque.
#[derive(Debug, Clone, PartialEq)]
pub struct IsometricTrial {
    /// Knee flexion at which the dynamometer held the knee (degrees).
    pub angle_deg: Vec<f64>,
    /// Pulse width of the train (µs).
    pub pulse_width_us: Vec<f64>,
    /// Frequency of the train (Hz).
    pub frequency_hz: Vec<f64>,
    /// Mean active extension torque over the plateau window (N·m): the dynamometer's
    /// reading with the relaxed leg's torque at that angle subtracted.
    pub torque_n_m: Vec<f64>,
}

/// Every trial of a protocol; the optional ones may be absent.
#[derive(Debug, Clone, PartialEq)]
pub struct Protocol {
    /// (a) geometry; `None`: the model's geometry is taken as given.
    pub geometry: Option<GeometryTrial>,
    /// (b) static torques.
    pub passive_static: Option<StaticTrial>,
    /// (b) pendulum drop.
    pub pendulum: Option<AngleTrial>,
    /// (c) force–length.
    pub force_length: Option<IsometricTrial>,
    /// (d) recruitment.
    pub recruitment: Option<IsometricTrial>,
    /// (e) dynamic trial.
    pub dynamic: Option<AngleTrial>,
    /// (f) the dynamic trial repeated in a later session.
    pub dynamic_repeat: Option<AngleTrial>,
}

/// Measurement noise added by [`simulate_protocol`]: zero-mean Gaussian, independent
/// per sample, standard deviations in the stated units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Noise {
    /// Goniometer noise on knee angles (degrees).
    pub angle_deg: f64,
    /// Dynamometer noise on a static torque reading (N·m).
    pub torque_n_m: f64,
    /// Error of an isometric plateau torque (N·m): contraction-to-contraction
    /// variability of the mean over the plateau window (the sensor's own noise averages
    /// out over the window's 500 samples).
    pub plateau_torque_n_m: f64,
    /// Error of an estimated muscle-tendon length (m).
    pub length_m: f64,
}

impl Noise {
    /// The range of the goniometer noise (deg, standard deviation).
    pub const ANGLE_DEG: Interval = Interval::closed(0.0, 10.0);
    /// The range of the static torque noise (N·m, standard deviation).
    pub const TORQUE_N_M: Interval = Interval::closed(0.0, 50.0);
    /// The range of the isometric plateau torque noise (N·m, standard deviation).
    pub const PLATEAU_TORQUE_N_M: Interval = Interval::closed(0.0, 50.0);
    /// The range of the length noise (m, standard deviation).
    pub const LENGTH_M: Interval = Interval::closed(0.0, 0.05);

    /// Checks every level against its range.
    pub fn validate(&self) -> Result<()> {
        let id = |e: Error| Error::Identification(e.to_string().replace("simulation: ", ""));
        Self::ANGLE_DEG
            .check("noise angle_deg", "deg", self.angle_deg)
            .map_err(id)?;
        Self::TORQUE_N_M
            .check("noise torque_n_m", "N·m", self.torque_n_m)
            .map_err(id)?;
        Self::PLATEAU_TORQUE_N_M
            .check("noise plateau_torque_n_m", "N·m", self.plateau_torque_n_m)
            .map_err(id)?;
        Self::LENGTH_M
            .check("noise length_m", "m", self.length_m)
            .map_err(id)?;
        Ok(())
    }

    /// No noise.
    pub const NONE: Noise = Noise {
        angle_deg: 0.0,
        torque_n_m: 0.0,
        plateau_torque_n_m: 0.0,
        length_m: 0.0,
    };
    /// The levels this project calls realistic: goniometer 0.5°, dynamometer 0.5 N·m
    /// per static reading, 0.2 N·m between isometric plateaus (about 2–3 % of the
    /// default model's plateau torques), lengths 1 mm.
    pub const REALISTIC: Noise = Noise {
        angle_deg: 0.5,
        torque_n_m: 0.5,
        plateau_torque_n_m: 0.2,
        length_m: 1.0e-3,
    };
}

/// Settings of [`simulate_protocol`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProtocolOptions {
    /// The noise added to the measurements.
    pub noise: Noise,
    /// Seed of the noise generator (the same seed gives the same files).
    pub seed: u64,
    /// Fcm of the later session as a fraction of the model's (the repeat trial, step
    /// (f)); 1 leaves it unchanged.
    pub later_session_fcm_factor: f64,
}

impl ProtocolOptions {
    /// The range of [`ProtocolOptions::later_session_fcm_factor`] (dimensionless).
    pub const LATER_FCM_FACTOR: Interval = Interval::above(0.0, 2.0);
}

impl Default for ProtocolOptions {
    fn default() -> Self {
        ProtocolOptions {
            noise: Noise::NONE,
            seed: 1,
            later_session_fcm_factor: 0.75,
        }
    }
}

/// Gaussian noise from a SplitMix64 stream (Box–Muller), reproducible by seed.
#[derive(Debug, Clone)]
pub(crate) struct Gauss {
    state: u64,
}

impl Gauss {
    pub(crate) fn new(seed: u64) -> Self {
        Gauss { state: seed }
    }
    fn uniform(&mut self) -> f64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        ((z >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }
    pub(crate) fn sample(&mut self, sigma: f64) -> f64 {
        if sigma == 0.0 {
            return 0.0;
        }
        let (u1, u2) = (self.uniform(), self.uniform());
        sigma * (-2.0 * u1.ln()).sqrt() * (2.0 * core::f64::consts::PI * u2).cos()
    }
}

/// The protocol's design: angles, widths, the stimulation profile of the dynamic
/// trial. Every trial of [`simulate_protocol`] follows it.
pub mod design {
    /// (a) angles of the length estimates (degrees).
    pub fn geometry_angles_deg() -> Vec<f64> {
        (0..=9).map(|i| 10.0 * i as f64).collect()
    }
    /// (b) static angles: from rest (90°) to full extension in 5° steps (degrees).
    pub fn static_angles_deg() -> Vec<f64> {
        (0..=18).map(|i| 90.0 - 5.0 * i as f64).collect()
    }
    /// (b) the pendulum is released at rest velocity from this flexion (degrees).
    pub const PENDULUM_RELEASE_DEG: f64 = 30.0;
    /// (b) pendulum recording length (s).
    pub const PENDULUM_S: f64 = 5.0;
    /// Sampling interval of the goniometer (s): 100 Hz, as paper 1.
    pub const ANGLE_SAMPLE_S: f64 = 0.01;
    /// (c) angles of the force–length contractions: 20° to 100° in 5° steps (degrees).
    pub fn force_length_angles_deg() -> Vec<f64> {
        (0..=16).map(|i| 20.0 + 5.0 * i as f64).collect()
    }
    /// (c) the one stimulation level of the force–length contractions (µs).
    pub const FORCE_LENGTH_PW_US: f64 = 400.0;
    /// Stimulation frequency of every trial (Hz), as paper 1.
    pub const FREQUENCY_HZ: f64 = 20.0;
    /// Stimulation amplitude written in the dynamic trials (mA).
    pub const AMPLITUDE_MA: f64 = 40.0;
    /// (d) pulse widths of the recruitment contractions (µs).
    pub fn recruitment_pw_us() -> Vec<f64> {
        (1..=21).map(|i| 20.0 * i as f64).collect()
    }
    /// (e) the dynamic trial's quadriceps pulse width at time `t` (s): a ramp in five
    /// 0.1 s steps to 350 µs, held to 1.5 s, off, 200 µs from 3 to 4 s, off; 6 s.
    pub fn dynamic_pw_us(t: f64) -> f64 {
        if t < 0.5 {
            70.0 * ((t / 0.1 + 1e-9).floor() + 1.0)
        } else if t < 1.5 {
            350.0
        } else if (3.0..4.0).contains(&t) {
            200.0
        } else {
            0.0
        }
    }
    /// (e) length of the dynamic trial (s).
    pub const DYNAMIC_S: f64 = 6.0;
}

fn times(duration: f64) -> Vec<f64> {
    let n = (duration / design::ANGLE_SAMPLE_S).round() as usize;
    (0..=n).map(|i| i as f64 * design::ANGLE_SAMPLE_S).collect()
}

fn dynamic_trial(model: &KneeParams<f64>, noise: &Noise, g: &mut Gauss) -> Result<AngleTrial> {
    let t_s = times(design::DYNAMIC_S);
    let pw: Vec<f64> = t_s.iter().map(|&t| design::dynamic_pw_us(t)).collect();
    let hz = vec![design::FREQUENCY_HZ; t_s.len()];
    let amp = vec![design::AMPLITUDE_MA; t_s.len()];
    let pattern = pattern_from_columns(&t_s, &pw, &hz, &amp)?;
    let angles = knee_angles(model, &pattern, None, &t_s)?;
    Ok(AngleTrial {
        angle_deg: angles
            .iter()
            .map(|a| a + g.sample(noise.angle_deg))
            .collect(),
        t_s,
        pulse_width_us: pw,
        frequency_hz: hz,
        amplitude_ma: amp,
    })
}

/// Produces every trial of the protocol from a known model, with the given noise.
/// The repeat of the dynamic trial (step f) uses the model with Fcm scaled by
/// `later_session_fcm_factor`.
pub fn simulate_protocol(model: &KneeParams<f64>, options: &ProtocolOptions) -> Result<Protocol> {
    model.validate().map_err(|error| Error::ModelValue {
        origin: None,
        error,
    })?;
    let n = &options.noise;
    n.validate()?;
    ProtocolOptions::LATER_FCM_FACTOR
        .check(
            "later_session_fcm_factor",
            "",
            options.later_session_fcm_factor,
        )
        .map_err(|e| Error::Identification(e.to_string().replace("simulation: ", "")))?;
    let mut g = Gauss::new(options.seed);
    let q = &model.quadriceps;
    let j = &model.joint;

    let angle_deg = design::geometry_angles_deg();
    let geometry = GeometryTrial {
        length_m: angle_deg
            .iter()
            .map(|a| q.l_ext + q.moment_arm * a.to_radians() + g.sample(n.length_m))
            .collect(),
        angle_deg,
    };

    let angle_deg = design::static_angles_deg();
    let passive_static = StaticTrial {
        torque_n_m: angle_deg
            .iter()
            .map(|a| {
                j.static_torque * (j.rest_angle - a.to_radians()).sin() + g.sample(n.torque_n_m)
            })
            .collect(),
        angle_deg,
    };

    let t_s = times(design::PENDULUM_S);
    let off = vec![0.0; t_s.len()];
    let pattern = pattern_from_columns(&t_s, &off, &vec![design::FREQUENCY_HZ; t_s.len()], &off)?;
    let angles = knee_angles(
        model,
        &pattern,
        Some(design::PENDULUM_RELEASE_DEG.to_radians()),
        &t_s,
    )?;
    let pendulum = AngleTrial {
        angle_deg: angles.iter().map(|a| a + g.sample(n.angle_deg)).collect(),
        t_s,
        pulse_width_us: off.clone(),
        frequency_hz: off.clone(),
        amplitude_ma: off,
    };

    let iso = |angles: Vec<f64>, pws: Vec<f64>, g: &mut Gauss| -> Result<IsometricTrial> {
        let mut torque = Vec::with_capacity(angles.len());
        for (a, pw) in angles.iter().zip(&pws) {
            let t = isometric_plateau(q, a.to_radians(), *pw, design::FREQUENCY_HZ)?;
            torque.push(t + g.sample(n.plateau_torque_n_m));
        }
        Ok(IsometricTrial {
            frequency_hz: vec![design::FREQUENCY_HZ; angles.len()],
            angle_deg: angles,
            pulse_width_us: pws,
            torque_n_m: torque,
        })
    };
    let fl_angles = design::force_length_angles_deg();
    let m = fl_angles.len();
    let force_length = iso(fl_angles, vec![design::FORCE_LENGTH_PW_US; m], &mut g)?;
    // (d) at the true model's optimal angle: where the CE is at its rest length with
    // a slack series element, L(θ) = L0, rounded to the dynamometer's 1° setting.
    let opt = ((q.l0 - q.l_ext) / q.moment_arm).to_degrees().round();
    let pws = design::recruitment_pw_us();
    let recruitment = iso(vec![opt; pws.len()], pws, &mut g)?;

    let dynamic = dynamic_trial(model, n, &mut g)?;
    let mut later = *model;
    later.quadriceps.f_cm *= options.later_session_fcm_factor;
    later.validate().map_err(|error| Error::ModelValue {
        origin: None,
        error,
    })?;
    let dynamic_repeat = dynamic_trial(&later, n, &mut g)?;

    Ok(Protocol {
        geometry: Some(geometry),
        passive_static: Some(passive_static),
        pendulum: Some(pendulum),
        force_length: Some(force_length),
        recruitment: Some(recruitment),
        dynamic: Some(dynamic),
        dynamic_repeat: Some(dynamic_repeat),
    })
}

const GEOMETRY_COLS: [&str; 2] = ["knee_flexion_deg", "quadriceps_length_m"];
const STATIC_COLS: [&str; 2] = ["knee_flexion_deg", "holding_torque_N_m"];
const PENDULUM_COLS: [&str; 2] = ["t_s", "knee_flexion_deg"];
const ISO_COLS: [&str; 4] = [
    "knee_flexion_deg",
    "pulse_width_us",
    "frequency_Hz",
    "active_torque_N_m",
];
const DYNAMIC_COLS: [&str; 4] = ["t_s", "knee_flexion_deg", "pulse_width_us", "frequency_Hz"];
const DYNAMIC_OPT: [&str; 1] = ["amplitude_mA"];

/// The physical range of each column a protocol file may have (its unit in its name):
/// knee flexion −30° (hyperextension) to 180°, torques within ±1000 N·m, lengths to
/// 2 m, times to an hour, amplitudes to the stimulator's 130 mA (pulse widths and
/// frequencies are checked per trial, against 420 µs and 100 Hz).
pub const COLUMN_RANGES: [(&str, Interval, &str); 6] = [
    ("knee_flexion_deg", Interval::closed(-30.0, 180.0), "deg"),
    (
        "holding_torque_N_m",
        Interval::closed(-1000.0, 1000.0),
        "N·m",
    ),
    (
        "active_torque_N_m",
        Interval::closed(-1000.0, 1000.0),
        "N·m",
    ),
    ("quadriceps_length_m", Interval::closed(0.0, 2.0), "m"),
    ("t_s", Interval::closed(0.0, 3600.0), "s"),
    ("amplitude_mA", Interval::closed(0.0, 130.0), "mA"),
];

/// Checks every value of the columns of [`COLUMN_RANGES`] against its range, naming the
/// file, row and column (a value such as 1e308 would otherwise be fitted silently).
pub fn check_ranges(t: &Table, path: &Path) -> Result<()> {
    for (name, range, unit) in COLUMN_RANGES {
        check_column(
            t,
            name,
            |v| range.contains(v),
            &format!("{unit} is outside {range} {unit}"),
            path,
        )?;
    }
    Ok(())
}

/// [`Table::load`], then [`check_ranges`].
fn load_table(path: &Path, required: &[&str], optional: &[&str]) -> Result<Table> {
    let t = Table::load(path, required, optional)?;
    check_ranges(&t, path)?;
    Ok(t)
}

fn table(names: &[&str], cols: Vec<Vec<f64>>) -> Table {
    Table {
        names: names.iter().map(|s| s.to_string()).collect(),
        columns: cols,
    }
}

fn col(t: &Table, name: &str) -> Vec<f64> {
    t.col(name).map(<[f64]>::to_vec).unwrap_or_default()
}

fn check_time(t: &Table, path: &Path) -> Result<()> {
    let ts = col(t, "t_s");
    let err = |message: String| Error::Table {
        origin: Some(path.display().to_string()),
        message,
    };
    if ts.first() != Some(&0.0) {
        return Err(err("column 1 ('t_s'): the first time must be 0 s".into()));
    }
    for i in 1..ts.len() {
        if ts[i] <= ts[i - 1] {
            return Err(err(format!(
                "data row {}, column 't_s': {} s is not after the previous row's {} s",
                i + 1,
                ts[i],
                ts[i - 1]
            )));
        }
    }
    Ok(())
}

fn load_angle_trial(path: &Path, stimulated: bool) -> Result<AngleTrial> {
    let t = if stimulated {
        load_table(path, &DYNAMIC_COLS, &DYNAMIC_OPT)?
    } else {
        load_table(path, &PENDULUM_COLS, &[])?
    };
    check_time(&t, path)?;
    let n = t.rows();
    let amp = t
        .col("amplitude_mA")
        .map(<[f64]>::to_vec)
        // Amplitude does not enter the model; without the column, a sample with a
        // pulse width and a frequency is on (1 mA stands for "on").
        .unwrap_or_else(|| vec![if stimulated { 1.0 } else { 0.0 }; n]);
    if stimulated {
        check_column(
            &t,
            "pulse_width_us",
            |v| (0.0..=420.0).contains(&v),
            "µs is outside [0, 420] µs",
            path,
        )?;
        check_column(
            &t,
            "frequency_Hz",
            |v| (0.0..=100.0).contains(&v),
            "Hz is outside [0, 100] Hz",
            path,
        )?;
        check_column(&t, "amplitude_mA", |v| v >= 0.0, "mA is negative", path)?;
    }
    Ok(AngleTrial {
        t_s: col(&t, "t_s"),
        angle_deg: col(&t, "knee_flexion_deg"),
        pulse_width_us: t
            .col("pulse_width_us")
            .map_or_else(|| vec![0.0; n], <[f64]>::to_vec),
        frequency_hz: t
            .col("frequency_Hz")
            .map_or_else(|| vec![0.0; n], <[f64]>::to_vec),
        amplitude_ma: amp,
    })
}

fn load_iso(path: &Path) -> Result<IsometricTrial> {
    let t = load_table(path, &ISO_COLS, &[])?;
    check_column(
        &t,
        "pulse_width_us",
        |v| (0.0..=420.0).contains(&v),
        "µs is outside [0, 420] µs",
        path,
    )?;
    check_column(
        &t,
        "frequency_Hz",
        |v| v > 0.0 && v <= 100.0,
        "Hz is outside (0, 100] Hz",
        path,
    )?;
    Ok(IsometricTrial {
        angle_deg: col(&t, "knee_flexion_deg"),
        pulse_width_us: col(&t, "pulse_width_us"),
        frequency_hz: col(&t, "frequency_Hz"),
        torque_n_m: col(&t, "active_torque_N_m"),
    })
}

impl Protocol {
    /// Reads a protocol folder; absent files leave their trial `None` (the step that
    /// needs it then says so).
    pub fn load(dir: &Path) -> Result<Protocol> {
        if !dir.is_dir() {
            return Err(Error::Identification(format!(
                "{}: not a directory (expected a protocol folder, see docs/identification.md)",
                dir.display()
            )));
        }
        let p = |f: &str| {
            let path = dir.join(f);
            path.exists().then_some(path)
        };
        Ok(Protocol {
            geometry: p(files::GEOMETRY)
                .map(|path| -> Result<_> {
                    let t = load_table(&path, &GEOMETRY_COLS, &[])?;
                    Ok(GeometryTrial {
                        angle_deg: col(&t, GEOMETRY_COLS[0]),
                        length_m: col(&t, GEOMETRY_COLS[1]),
                    })
                })
                .transpose()?,
            passive_static: p(files::PASSIVE_STATIC)
                .map(|path| -> Result<_> {
                    let t = load_table(&path, &STATIC_COLS, &[])?;
                    Ok(StaticTrial {
                        angle_deg: col(&t, STATIC_COLS[0]),
                        torque_n_m: col(&t, STATIC_COLS[1]),
                    })
                })
                .transpose()?,
            pendulum: p(files::PENDULUM)
                .map(|path| load_angle_trial(&path, false))
                .transpose()?,
            force_length: p(files::FORCE_LENGTH)
                .map(|path| load_iso(&path))
                .transpose()?,
            recruitment: p(files::RECRUITMENT)
                .map(|path| load_iso(&path))
                .transpose()?,
            dynamic: p(files::DYNAMIC)
                .map(|path| load_angle_trial(&path, true))
                .transpose()?,
            dynamic_repeat: p(files::DYNAMIC_REPEAT)
                .map(|path| load_angle_trial(&path, true))
                .transpose()?,
        })
    }

    /// Writes every trial present into `dir` (created if needed), one file per trial,
    /// each atomically.
    pub fn save(&self, dir: &Path) -> Result<()> {
        std::fs::create_dir_all(dir).map_err(|error| Error::Io {
            action: "cannot create",
            path: dir.to_path_buf(),
            error,
        })?;
        if let Some(g) = &self.geometry {
            table(
                &GEOMETRY_COLS,
                vec![g.angle_deg.clone(), g.length_m.clone()],
            )
            .save(&dir.join(files::GEOMETRY))?;
        }
        if let Some(s) = &self.passive_static {
            table(
                &STATIC_COLS,
                vec![s.angle_deg.clone(), s.torque_n_m.clone()],
            )
            .save(&dir.join(files::PASSIVE_STATIC))?;
        }
        if let Some(p) = &self.pendulum {
            table(&PENDULUM_COLS, vec![p.t_s.clone(), p.angle_deg.clone()])
                .save(&dir.join(files::PENDULUM))?;
        }
        for (trial, name) in [
            (&self.force_length, files::FORCE_LENGTH),
            (&self.recruitment, files::RECRUITMENT),
        ] {
            if let Some(i) = trial {
                table(
                    &ISO_COLS,
                    vec![
                        i.angle_deg.clone(),
                        i.pulse_width_us.clone(),
                        i.frequency_hz.clone(),
                        i.torque_n_m.clone(),
                    ],
                )
                .save(&dir.join(name))?;
            }
        }
        for (trial, name) in [
            (&self.dynamic, files::DYNAMIC),
            (&self.dynamic_repeat, files::DYNAMIC_REPEAT),
        ] {
            if let Some(d) = trial {
                table(
                    &[DYNAMIC_COLS.as_slice(), DYNAMIC_OPT.as_slice()].concat(),
                    vec![
                        d.t_s.clone(),
                        d.angle_deg.clone(),
                        d.pulse_width_us.clone(),
                        d.frequency_hz.clone(),
                        d.amplitude_ma.clone(),
                    ],
                )
                .save(&dir.join(name))?;
            }
        }
        Ok(())
    }
}
