//! The co-actuation input: one gait cycle's joint kinematics and net moments, and per
//! muscle its Thelen parameters, musculotendon length and velocity and moment arms.
//!
//! The dataset is assembled from three parts, each with its own loader, so that another
//! source (OpenSim `.sto` inverse-dynamics output and MuscleAnalysis tables) only needs
//! to produce the same parts and call [`Dataset::from_parts`]:
//!
//! * [`GaitCycle`]: `gait_cycle.csv` (time, joint angles, velocities, net moments);
//! * [`MuscleSpec`]s: `muscles.csv` (one row per muscle, Thelen 2003 parameters);
//! * [`MuscleKinematics`]: `muscle_kinematics.csv` (long format, one row per frame and
//!   muscle: length, velocity, moment arm about each joint).
//!
//! Column names and units are those of `data/gait2392_walk/README.md`.

use std::path::{Path, PathBuf};

use myostim_core::hill::ThelenParams;

use crate::csvtable::{CsvRules, CsvTable, TextTable};
use crate::muscle::thelen_params;
use crate::{Error, Result};

/// The joints of the sagittal problem, in the dataset's coordinate names (OpenSim
/// gait2392): hip flexion (+ flexion), knee angle (+ extension), ankle angle
/// (+ dorsiflexion).
pub const JOINTS: [&str; 3] = ["hip_flexion_r", "knee_angle_r", "ankle_angle_r"];

/// The short joint names used in the moment-arm columns (`moment_arm_<joint>_m`).
pub const JOINT_SHORT: [&str; 3] = ["hip", "knee", "ankle"];

/// One gait cycle's joint data, one entry per frame.
#[derive(Debug, Clone, PartialEq)]
pub struct GaitCycle {
    /// Frame times (s), strictly increasing and uniformly spaced.
    pub t_s: Vec<f64>,
    /// Percentage of the cycle (%).
    pub pct: Vec<f64>,
    /// Joint angles (rad), `[joint][frame]`.
    pub angle_rad: Vec<Vec<f64>>,
    /// Joint angular velocities (rad/s), `[joint][frame]`.
    pub velocity_rad_s: Vec<Vec<f64>>,
    /// Net joint moments from inverse dynamics (N·m), `[joint][frame]`, positive in the
    /// coordinate's positive direction.
    pub moment_nm: Vec<Vec<f64>>,
}

impl GaitCycle {
    /// Reads the columns `t_s`, `pct`, and per joint `<joint>_rad`, `<joint>_vel_rad_s`,
    /// `<joint>_moment_Nm` from a numeric table.
    pub fn from_table(table: &CsvTable) -> Result<Self> {
        let t_s = table.require_increasing("t_s")?.to_vec();
        let pct = table.require("pct")?.to_vec();
        let col = |suffix: &str| -> Result<Vec<Vec<f64>>> {
            JOINTS
                .iter()
                .map(|j| Ok(table.require(&format!("{j}{suffix}"))?.to_vec()))
                .collect()
        };
        Ok(GaitCycle {
            t_s,
            pct,
            angle_rad: col("_rad")?,
            velocity_rad_s: col("_vel_rad_s")?,
            moment_nm: col("_moment_Nm")?,
        })
    }

    /// Reads `gait_cycle.csv`.
    pub fn load_csv(path: &Path) -> Result<Self> {
        Self::from_table(&CsvTable::load(path)?)
    }

    /// Number of frames.
    pub fn frames(&self) -> usize {
        self.t_s.len()
    }
}

/// A muscle's name and Thelen 2003 parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct MuscleSpec {
    /// The model's name (`rect_fem_r`, …).
    pub name: String,
    /// Thelen 2003 parameters (F0 in N, lengths in m, pennation in rad, …).
    pub params: ThelenParams<f64>,
}

/// Per-muscle kinematics over the cycle, `[muscle][frame]`, in the order of the
/// [`MuscleSpec`]s they were read for.
#[derive(Debug, Clone, PartialEq)]
pub struct MuscleKinematics {
    /// Musculotendon length (m).
    pub length_m: Vec<Vec<f64>>,
    /// Musculotendon lengthening velocity (m/s; + lengthening).
    pub velocity_m_s: Vec<Vec<f64>>,
    /// Moment arms (m), `[muscle][joint][frame]`, r = −dL/dq.
    pub moment_arm_m: Vec<Vec<Vec<f64>>>,
}

/// The assembled, checked input of a co-actuation run.
#[derive(Debug, Clone, PartialEq)]
pub struct Dataset {
    /// Joint names ([`JOINTS`]).
    pub joints: Vec<String>,
    /// The gait cycle.
    pub gait: GaitCycle,
    /// The muscles.
    pub muscles: Vec<MuscleSpec>,
    /// Their kinematics, in the same order.
    pub kinematics: MuscleKinematics,
    /// Where the data came from (for reports).
    pub origin: String,
}

/// The Thelen parameter columns of `muscles.csv` beyond the four main ones, with the
/// override names of [`crate::muscle::THELEN_OVERRIDES`] they set.
const PARAM_COLUMNS: [(&str, &str); 9] = [
    (
        "max_contraction_velocity_lopt_per_s",
        "max_contraction_velocity",
    ),
    ("activation_time_constant_s", "activation_time_constant"),
    ("deactivation_time_constant_s", "deactivation_time_constant"),
    ("FmaxTendonStrain", "fmax_tendon_strain"),
    ("FmaxMuscleStrain", "fmax_muscle_strain"),
    ("KshapeActive", "kshape_active"),
    ("KshapePassive", "kshape_passive"),
    ("Af", "af"),
    ("Flen", "flen"),
];

/// Reads a muscles table (`muscles.csv` layout): `name`, `max_isometric_force_N`,
/// `optimal_fiber_length_m`, `tendon_slack_length_m`, `pennation_angle_rad`, and the
/// optional Thelen columns (absent ones keep OpenSim 4.6's defaults). Each muscle is
/// validated; an error names the file, the line and the parameter.
pub fn load_muscles_csv(path: &Path) -> Result<Vec<MuscleSpec>> {
    let t = TextTable::load(path, &CsvRules::default())?;
    let name = t.column("name")?;
    let main = [
        t.column("max_isometric_force_N")?,
        t.column("optimal_fiber_length_m")?,
        t.column("tendon_slack_length_m")?,
        t.column("pennation_angle_rad")?,
    ];
    let extra: Vec<(usize, &str)> = PARAM_COLUMNS
        .iter()
        .filter_map(|(c, o)| t.column(c).ok().map(|i| (i, *o)))
        .collect();
    let mut out: Vec<MuscleSpec> = Vec::with_capacity(t.rows.len());
    for r in 0..t.rows.len() {
        let line = t.rows[r].0;
        let n = t.text(r, name).to_string();
        if n.is_empty() {
            return Err(t.error(format!("line {line}: empty muscle name")));
        }
        if out.iter().any(|m| m.name == n) {
            return Err(t.error(format!("line {line}: muscle '{n}' listed twice")));
        }
        let mut v = [0.0; 4];
        for (slot, &c) in v.iter_mut().zip(main.iter()) {
            *slot = t.number(r, c)?;
        }
        let mut overrides = Vec::with_capacity(extra.len());
        for &(c, o) in &extra {
            overrides.push((o.to_string(), t.number(r, c)?));
        }
        let params = thelen_params(v[0], v[1], v[2], v[3], &overrides)
            .map_err(|e| t.error(format!("line {line}, muscle '{n}': {e}")))?;
        out.push(MuscleSpec { name: n, params });
    }
    if out.is_empty() {
        return Err(t.error("no muscle rows".into()));
    }
    Ok(out)
}

/// Reads the long-format kinematics (`muscle_kinematics.csv` layout: `frame`, `muscle`,
/// `mtu_length_m`, `mtu_velocity_m_s`, `moment_arm_<hip|knee|ankle>_m`) for the given
/// muscles over `frames` frames. Every (muscle, frame) pair must appear exactly once;
/// rows of other muscles are ignored.
pub fn load_kinematics_csv(
    path: &Path,
    muscles: &[MuscleSpec],
    frames: usize,
) -> Result<MuscleKinematics> {
    let t = TextTable::load(path, &CsvRules::default())?;
    let c_frame = t.column("frame")?;
    let c_muscle = t.column("muscle")?;
    let c_len = t.column("mtu_length_m")?;
    let c_vel = t.column("mtu_velocity_m_s")?;
    let c_arm: Vec<usize> = JOINT_SHORT
        .iter()
        .map(|j| t.column(&format!("moment_arm_{j}_m")))
        .collect::<Result<_>>()?;
    let nm = muscles.len();
    let nan = f64::NAN;
    let mut k = MuscleKinematics {
        length_m: vec![vec![nan; frames]; nm],
        velocity_m_s: vec![vec![nan; frames]; nm],
        moment_arm_m: vec![vec![vec![nan; frames]; JOINTS.len()]; nm],
    };
    let mut seen = vec![vec![false; frames]; nm];
    for r in 0..t.rows.len() {
        let line = t.rows[r].0;
        let Some(j) = muscles.iter().position(|m| m.name == t.text(r, c_muscle)) else {
            continue;
        };
        let f = t.number(r, c_frame)?;
        if !(f >= 0.0 && f.fract() == 0.0 && (f as usize) < frames) {
            return Err(t.error(format!(
                "line {line}: frame {f} is not an integer in 0..{frames} (the gait cycle has {frames} frames)"
            )));
        }
        let i = f as usize;
        if seen[j][i] {
            return Err(t.error(format!(
                "line {line}: muscle '{}' frame {i} appears twice",
                muscles[j].name
            )));
        }
        seen[j][i] = true;
        let len = t.number(r, c_len)?;
        if len <= 0.0 {
            return Err(t.error(format!(
                "line {line}, column {} (mtu_length_m): {len} is not a positive length (m)",
                c_len + 1
            )));
        }
        k.length_m[j][i] = len;
        k.velocity_m_s[j][i] = t.number(r, c_vel)?;
        for (q, &c) in c_arm.iter().enumerate() {
            k.moment_arm_m[j][q][i] = t.number(r, c)?;
        }
    }
    for (j, s) in seen.iter().enumerate() {
        if let Some(i) = s.iter().position(|x| !x) {
            return Err(t.error(format!(
                "muscle '{}' has no row for frame {i} ({} of {frames} frames missing)",
                muscles[j].name,
                s.iter().filter(|x| !**x).count()
            )));
        }
    }
    Ok(k)
}

impl Dataset {
    /// Assembles and checks the parts: every history has one entry per frame, the
    /// frames are uniformly spaced (to 1e-4 of the step: the dataset's times carry 8
    /// significant digits), there is at least one muscle and
    /// three frames.
    pub fn from_parts(
        gait: GaitCycle,
        muscles: Vec<MuscleSpec>,
        kinematics: MuscleKinematics,
        origin: String,
    ) -> Result<Self> {
        let n = gait.frames();
        let bad = |m: String| Error::Coactuation(format!("{origin}: {m}"));
        if n < 3 {
            return Err(bad(format!(
                "the gait cycle has {n} frames, at least 3 are needed"
            )));
        }
        let dt = (gait.t_s[n - 1] - gait.t_s[0]) / (n - 1) as f64;
        if let Some(k) = gait
            .t_s
            .windows(2)
            .position(|w| ((w[1] - w[0]) - dt).abs() > 1e-4 * dt)
        {
            return Err(bad(format!(
                "frames are not uniformly spaced: frame {} is {} s after the previous, the mean step is {dt} s",
                k + 1,
                gait.t_s[k + 1] - gait.t_s[k]
            )));
        }
        let joint_cols = [&gait.angle_rad, &gait.velocity_rad_s, &gait.moment_nm];
        if gait.pct.len() != n
            || joint_cols
                .iter()
                .any(|c| c.len() != JOINTS.len() || c.iter().any(|v| v.len() != n))
        {
            return Err(bad(
                "a joint column does not have one value per frame".into()
            ));
        }
        let nm = muscles.len();
        if nm == 0 {
            return Err(bad("no muscles".into()));
        }
        let k = &kinematics;
        if k.length_m.len() != nm || k.velocity_m_s.len() != nm || k.moment_arm_m.len() != nm {
            return Err(bad("the kinematics do not have one entry per muscle".into()));
        }
        for j in 0..nm {
            let name = &muscles[j].name;
            if k.length_m[j].len() != n
                || k.velocity_m_s[j].len() != n
                || k.moment_arm_m[j].len() != JOINTS.len()
                || k.moment_arm_m[j].iter().any(|r| r.len() != n)
            {
                return Err(bad(format!(
                    "muscle '{name}': the kinematics do not have one value per frame"
                )));
            }
            let all = k.length_m[j]
                .iter()
                .chain(&k.velocity_m_s[j])
                .chain(k.moment_arm_m[j].iter().flatten());
            if all.clone().any(|v| !v.is_finite()) {
                return Err(bad(format!(
                    "muscle '{name}': a kinematic value is not finite"
                )));
            }
            if k.moment_arm_m[j].iter().flatten().all(|r| *r == 0.0) {
                return Err(bad(format!(
                    "muscle '{name}' has a zero moment arm about every joint at every frame"
                )));
            }
        }
        Ok(Dataset {
            joints: JOINTS.iter().map(|s| s.to_string()).collect(),
            gait,
            muscles,
            kinematics,
            origin,
        })
    }

    /// Loads the CSV layout of `data/gait2392_walk/` from `dir`: `gait_cycle.csv`, the
    /// muscles table (`muscles` if given, else `dir/muscles.csv`) and the kinematics
    /// (`kinematics` if given; else, for a muscles file `X_muscles.csv` or
    /// `muscles.csv`, `X_muscle_kinematics.csv` or `muscle_kinematics.csv` beside it).
    pub fn load_csv_dir(
        dir: &Path,
        muscles: Option<&Path>,
        kinematics: Option<&Path>,
    ) -> Result<Self> {
        let gait = GaitCycle::load_csv(&dir.join("gait_cycle.csv"))?;
        let mpath: PathBuf = muscles
            .map(Path::to_path_buf)
            .unwrap_or_else(|| dir.join("muscles.csv"));
        let specs = load_muscles_csv(&mpath)?;
        let kpath = match kinematics {
            Some(p) => p.to_path_buf(),
            None => kinematics_beside(&mpath)?,
        };
        let kin = load_kinematics_csv(&kpath, &specs, gait.frames())?;
        Self::from_parts(gait, specs, kin, dir.display().to_string())
    }

    /// Number of frames.
    pub fn frames(&self) -> usize {
        self.gait.frames()
    }

    /// The frame interval (s).
    pub fn dt(&self) -> f64 {
        let n = self.frames();
        (self.gait.t_s[n - 1] - self.gait.t_s[0]) / (n - 1) as f64
    }

    /// Keeps only the named muscles, in the order given; an unknown name is an error
    /// listing the known ones.
    pub fn select_muscles(&self, names: &[&str]) -> Result<Self> {
        let mut out = self.clone();
        let mut idx = Vec::with_capacity(names.len());
        for n in names {
            let i = self
                .muscles
                .iter()
                .position(|m| m.name == *n)
                .ok_or_else(|| {
                    Error::Coactuation(format!(
                        "no muscle '{n}' in the dataset (muscles: {})",
                        self.muscles
                            .iter()
                            .map(|m| m.name.as_str())
                            .collect::<Vec<_>>()
                            .join(", ")
                    ))
                })?;
            idx.push(i);
        }
        out.muscles = idx.iter().map(|&i| self.muscles[i].clone()).collect();
        let k = &self.kinematics;
        out.kinematics = MuscleKinematics {
            length_m: idx.iter().map(|&i| k.length_m[i].clone()).collect(),
            velocity_m_s: idx.iter().map(|&i| k.velocity_m_s[i].clone()).collect(),
            moment_arm_m: idx.iter().map(|&i| k.moment_arm_m[i].clone()).collect(),
        };
        Ok(out)
    }
}

/// The kinematics file that goes with a muscles file.
fn kinematics_beside(muscles: &Path) -> Result<PathBuf> {
    let name = muscles
        .file_name()
        .and_then(|s| s.to_str())
        .unwrap_or_default();
    let stem = name.strip_suffix("muscles.csv").ok_or_else(|| {
        Error::Coactuation(format!(
            "cannot tell the kinematics file of {} (its name does not end in 'muscles.csv'); give it explicitly",
            muscles.display()
        ))
    })?;
    Ok(muscles.with_file_name(format!("{stem}muscle_kinematics.csv")))
}

/// The OpenSim files of one gait cycle in a directory, read by [`Dataset::load_sto_dir`]
/// and written by [`Dataset::save_sto_dir`]. Every table has a `time` column (s), the
/// same in all of them (to 1e-9 s); the joint columns are the coordinate names
/// ([`JOINTS`]), the muscle columns the muscle names.
pub mod sto_names {
    /// Inverse dynamics (OpenSim's `inverse_dynamics.sto`): `<joint>_moment` (N·m).
    pub const MOMENTS: &str = "inverse_dynamics.sto";
    /// Coordinates (`_Kinematics_q.sto` or a `.mot`): `<joint>` (rad, or degrees when
    /// `inDegrees=yes`).
    pub const COORDINATES: &str = "coordinates.sto";
    /// Optional: coordinate speeds (`_Kinematics_u.sto`): `<joint>` (rad/s, or deg/s);
    /// without it, central differences of the coordinates (one-sided at the ends).
    pub const SPEEDS: &str = "speeds.sto";
    /// MuscleAnalysis musculotendon lengths (`_MuscleAnalysis_Length.sto`): `<muscle>` (m).
    pub const LENGTHS: &str = "MuscleAnalysis_Length.sto";
    /// Optional: musculotendon lengthening speeds (m/s, + = lengthening); without it,
    /// central differences of the lengths.
    pub const MTU_VELOCITIES: &str = "MuscleAnalysis_LengtheningSpeed.sto";
    /// MuscleAnalysis moment arms about `<joint>`: `MuscleAnalysis_MomentArm_<joint>.sto`,
    /// `<muscle>` (m).
    pub fn moment_arm(joint: &str) -> String {
        format!("MuscleAnalysis_MomentArm_{joint}.sto")
    }
}

/// Central differences of `x` on `t` (one-sided at the ends).
fn differentiate(t: &[f64], x: &[f64]) -> Vec<f64> {
    let n = x.len();
    (0..n)
        .map(|i| {
            let (a, b) = (i.saturating_sub(1), (i + 1).min(n - 1));
            (x[b] - x[a]) / (t[b] - t[a])
        })
        .collect()
}

impl Dataset {
    /// Reads one gait cycle from OpenSim files in `dir` (names in [`sto_names`]) and the
    /// muscles' Thelen parameters from a `muscles.csv` table; every named muscle must have
    /// a column in the length and moment-arm tables.
    pub fn load_sto_dir(dir: &Path, muscles: &Path) -> Result<Self> {
        use crate::opensim::StoTable;
        let specs = load_muscles_csv(muscles)?;
        let load = |name: &str| StoTable::load(&dir.join(name));
        let optional = |name: &str| -> Result<Option<StoTable>> {
            let p = dir.join(name);
            if p.exists() {
                Ok(Some(StoTable::load(&p)?))
            } else {
                Ok(None)
            }
        };
        let moments = load(sto_names::MOMENTS)?;
        let t_s = moments.time().to_vec();
        let n = t_s.len();
        let bad = |name: &str, m: String| Error::Table {
            origin: Some(dir.join(name).display().to_string()),
            message: m,
        };
        let same_time = |name: &str, t: &StoTable| -> Result<()> {
            let tt = t.time();
            if tt.len() != n {
                return Err(bad(
                    name,
                    format!("{} rows, but {} has {n}", tt.len(), sto_names::MOMENTS),
                ));
            }
            if let Some(i) = (0..n).find(|&i| (tt[i] - t_s[i]).abs() > 1e-9) {
                return Err(bad(
                    name,
                    format!(
                        "row {}: time {} s differs from {} s in {}",
                        i + 1,
                        tt[i],
                        t_s[i],
                        sto_names::MOMENTS
                    ),
                ));
            }
            Ok(())
        };
        let column = |name: &str, t: &StoTable, label: &str| -> Result<Vec<f64>> {
            t.column(label).map(<[f64]>::to_vec).ok_or_else(|| {
                bad(
                    name,
                    format!("no column '{label}' (columns: {})", t.labels.join(", ")),
                )
            })
        };
        let coords = load(sto_names::COORDINATES)?;
        same_time(sto_names::COORDINATES, &coords)?;
        let speeds = optional(sto_names::SPEEDS)?;
        if let Some(s) = &speeds {
            same_time(sto_names::SPEEDS, s)?;
        }
        let scale = |t: &StoTable| {
            if t.in_degrees {
                std::f64::consts::PI / 180.0
            } else {
                1.0
            }
        };
        let mut angle_rad = Vec::new();
        let mut velocity_rad_s = Vec::new();
        let mut moment_nm = Vec::new();
        for j in JOINTS {
            let a: Vec<f64> = column(sto_names::COORDINATES, &coords, j)?
                .iter()
                .map(|x| x * scale(&coords))
                .collect();
            let v = match &speeds {
                Some(s) => column(sto_names::SPEEDS, s, j)?
                    .iter()
                    .map(|x| x * scale(s))
                    .collect(),
                None => differentiate(&t_s, &a),
            };
            angle_rad.push(a);
            velocity_rad_s.push(v);
            moment_nm.push(column(
                sto_names::MOMENTS,
                &moments,
                &format!("{j}_moment"),
            )?);
        }
        let (t0, t1) = (t_s[0], t_s[n - 1]);
        let pct = t_s.iter().map(|t| 100.0 * (t - t0) / (t1 - t0)).collect();
        let gait = GaitCycle {
            t_s: t_s.clone(),
            pct,
            angle_rad,
            velocity_rad_s,
            moment_nm,
        };
        let lengths = load(sto_names::LENGTHS)?;
        same_time(sto_names::LENGTHS, &lengths)?;
        let vels = optional(sto_names::MTU_VELOCITIES)?;
        if let Some(v) = &vels {
            same_time(sto_names::MTU_VELOCITIES, v)?;
        }
        let arms: Vec<(String, StoTable)> = JOINTS
            .iter()
            .map(|j| {
                let name = sto_names::moment_arm(j);
                let t = load(&name)?;
                same_time(&name, &t)?;
                Ok((name, t))
            })
            .collect::<Result<_>>()?;
        let mut kin = MuscleKinematics {
            length_m: Vec::new(),
            velocity_m_s: Vec::new(),
            moment_arm_m: Vec::new(),
        };
        for m in &specs {
            let l = column(sto_names::LENGTHS, &lengths, &m.name)?;
            if let Some(i) = l.iter().position(|x| !(*x > 0.0)) {
                return Err(bad(
                    sto_names::LENGTHS,
                    format!(
                        "row {}, column '{}': {} is not a positive length (m)",
                        i + 1,
                        m.name,
                        l[i]
                    ),
                ));
            }
            let v = match &vels {
                Some(v) => column(sto_names::MTU_VELOCITIES, v, &m.name)?,
                None => differentiate(&t_s, &l),
            };
            kin.length_m.push(l);
            kin.velocity_m_s.push(v);
            kin.moment_arm_m.push(
                arms.iter()
                    .map(|(name, t)| column(name, t, &m.name))
                    .collect::<Result<_>>()?,
            );
        }
        Self::from_parts(gait, specs, kin, dir.display().to_string())
    }

    /// Writes the gait cycle and muscle kinematics as OpenSim files in `dir` (names in
    /// [`sto_names`], speeds and lengthening speeds included; angles in radians), each
    /// atomically; [`Dataset::load_sto_dir`] reads them back to the same dataset.
    pub fn save_sto_dir(&self, dir: &Path) -> Result<()> {
        use crate::opensim::StoTable;
        let t = &self.gait.t_s;
        let save = |file: &str, title: &str, labels: Vec<String>, cols: Vec<Vec<f64>>| {
            let mut l = vec!["time".to_string()];
            l.extend(labels);
            let mut c = vec![t.clone()];
            c.extend(cols);
            StoTable::new(Some(title.into()), false, l, c)?.save(&dir.join(file))
        };
        let joints: Vec<String> = self.joints.clone();
        save(
            sto_names::MOMENTS,
            "Inverse Dynamics Generalized Forces",
            joints.iter().map(|j| format!("{j}_moment")).collect(),
            self.gait.moment_nm.clone(),
        )?;
        save(
            sto_names::COORDINATES,
            "Coordinates",
            joints.clone(),
            self.gait.angle_rad.clone(),
        )?;
        save(
            sto_names::SPEEDS,
            "Speeds",
            joints.clone(),
            self.gait.velocity_rad_s.clone(),
        )?;
        let names: Vec<String> = self.muscles.iter().map(|m| m.name.clone()).collect();
        let k = &self.kinematics;
        save(
            sto_names::LENGTHS,
            "Length",
            names.clone(),
            k.length_m.clone(),
        )?;
        save(
            sto_names::MTU_VELOCITIES,
            "LengtheningSpeed",
            names.clone(),
            k.velocity_m_s.clone(),
        )?;
        for (q, j) in joints.iter().enumerate() {
            save(
                &sto_names::moment_arm(j),
                &format!("MomentArm_{j}"),
                names.clone(),
                k.moment_arm_m.iter().map(|m| m[q].clone()).collect(),
            )?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod sto_tests {
    use super::*;

    fn shipped() -> (PathBuf, Dataset) {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/gait2392_walk");
        let d = Dataset::load_csv_dir(&dir, None, None).unwrap();
        (dir, d)
    }

    #[test]
    fn shipped_dataset_round_trips_through_sto_and_solves_the_same() {
        use crate::coactuation::{capacity, solve_cycle, CoactOptions};
        let (dir, d) = shipped();
        let out = std::env::temp_dir().join(format!("myostim-sto-{}", std::process::id()));
        std::fs::create_dir_all(&out).unwrap();
        d.save_sto_dir(&out).unwrap();
        let back = Dataset::load_sto_dir(&out, &dir.join("muscles.csv")).unwrap();
        assert_eq!(back.gait.t_s, d.gait.t_s);
        assert_eq!(back.gait.moment_nm, d.gait.moment_nm);
        assert_eq!(back.gait.angle_rad, d.gait.angle_rad);
        assert_eq!(back.gait.velocity_rad_s, d.gait.velocity_rad_s);
        assert_eq!(back.kinematics, d.kinematics);
        for (a, b) in back.gait.pct.iter().zip(&d.gait.pct) {
            assert!((a - b).abs() < 1e-4, "pct {a} vs {b}");
        }
        let opts = CoactOptions::default();
        let r0 = solve_cycle(&d, &capacity(&d), &opts).unwrap();
        let r1 = solve_cycle(&back, &capacity(&back), &opts).unwrap();
        assert_eq!(r0.status, r1.status);
        assert_eq!(r0.activation, r1.activation);
        assert_eq!(r0.orthosis_nm, r1.orthosis_nm);

        // Without the speed files the velocities are central differences: the data's
        // MTU velocities are analytic (README: they match a central difference), so the
        // solution moves little.
        std::fs::remove_file(out.join(sto_names::SPEEDS)).unwrap();
        std::fs::remove_file(out.join(sto_names::MTU_VELOCITIES)).unwrap();
        let diff = Dataset::load_sto_dir(&out, &dir.join("muscles.csv")).unwrap();
        let r2 = solve_cycle(&diff, &capacity(&diff), &opts).unwrap();
        let worst = r0
            .activation
            .iter()
            .flatten()
            .zip(r2.activation.iter().flatten())
            .filter(|(a, b)| a.is_finite() && b.is_finite())
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(worst < 0.05, "activation moved by {worst}");

        // A missing muscle column is named, with the file.
        let lengths = out.join(sto_names::LENGTHS);
        let text = std::fs::read_to_string(&lengths).unwrap();
        std::fs::write(&lengths, text.replace("rect_fem_r", "rectus")).unwrap();
        let e = Dataset::load_sto_dir(&out, &dir.join("muscles.csv"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("rect_fem_r") && e.contains(sto_names::LENGTHS),
            "{e}"
        );
        std::fs::remove_dir_all(&out).unwrap();
    }
}
