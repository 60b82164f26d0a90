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

use crate::csvtable::CsvTable;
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

/// A CSV table with text and numeric columns (`muscles.csv`, the long kinematics file),
/// kept as text; numbers are parsed on access with errors naming line and column.
struct TextTable {
    origin: String,
    names: Vec<String>,
    /// (line number, fields).
    rows: Vec<(usize, Vec<String>)>,
}

impl TextTable {
    fn load(path: &Path) -> Result<Self> {
        let text = crate::io::read_text(path)?;
        let origin = path.display().to_string();
        let err = |message: String| Error::Table {
            origin: Some(origin.clone()),
            message,
        };
        let mut names: Option<Vec<String>> = None;
        let mut rows = Vec::new();
        for (i, raw) in text.lines().enumerate() {
            let line = raw.trim();
            if line.is_empty() || line.starts_with('#') {
                continue;
            }
            let fields: Vec<String> = line.split(',').map(|s| s.trim().to_string()).collect();
            match &names {
                None => names = Some(fields),
                Some(n) => {
                    if fields.len() != n.len() {
                        return Err(err(format!(
                            "line {}: {} values, the header has {} columns",
                            i + 1,
                            fields.len(),
                            n.len()
                        )));
                    }
                    rows.push((i + 1, fields));
                }
            }
        }
        let names = names.ok_or_else(|| err("no header line".into()))?;
        Ok(TextTable {
            origin,
            names,
            rows,
        })
    }

    fn err(&self, message: String) -> Error {
        Error::Table {
            origin: Some(self.origin.clone()),
            message,
        }
    }

    fn column(&self, name: &str) -> Result<usize> {
        self.names.iter().position(|n| n == name).ok_or_else(|| {
            self.err(format!(
                "no column '{name}' (columns: {})",
                self.names.join(", ")
            ))
        })
    }

    fn text(&self, row: usize, col: usize) -> &str {
        &self.rows[row].1[col]
    }

    fn number(&self, row: usize, col: usize) -> Result<f64> {
        let (line, fields) = &self.rows[row];
        let f = &fields[col];
        match f.parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(v),
            _ => Err(self.err(format!(
                "line {line}, column {} ({}): '{f}' is not a finite number",
                col + 1,
                self.names[col]
            ))),
        }
    }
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
    let t = TextTable::load(path)?;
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
            return Err(t.err(format!("line {line}: empty muscle name")));
        }
        if out.iter().any(|m| m.name == n) {
            return Err(t.err(format!("line {line}: muscle '{n}' listed twice")));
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
            .map_err(|e| t.err(format!("line {line}, muscle '{n}': {e}")))?;
        out.push(MuscleSpec { name: n, params });
    }
    if out.is_empty() {
        return Err(t.err("no muscle rows".into()));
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
    let t = TextTable::load(path)?;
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
            return Err(t.err(format!(
                "line {line}: frame {f} is not an integer in 0..{frames} (the gait cycle has {frames} frames)"
            )));
        }
        let i = f as usize;
        if seen[j][i] {
            return Err(t.err(format!(
                "line {line}: muscle '{}' frame {i} appears twice",
                muscles[j].name
            )));
        }
        seen[j][i] = true;
        let len = t.number(r, c_len)?;
        if len <= 0.0 {
            return Err(t.err(format!(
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
            return Err(t.err(format!(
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
