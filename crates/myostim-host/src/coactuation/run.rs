//! A whole co-actuation run, as the CLI (`myostim coactuate`) and Python
//! (`myostim.coactuate`) make it: step 1 ([`super::capacity`]), step 2 over one cycle
//! ([`super::solve_cycle`]) or repeated under fatigue
//! ([`super::fatigue::solve_fatigue`]), then the FES profiles ([`super::fes`]) of the
//! activations. The faces only convert their arguments into [`RunOptions`] and the
//! [`CoactRun`] into their outputs.

use myostim_core::activation::Hammerstein;
use myostim_core::inversion::Modulation;

use super::fatigue::{solve_fatigue, FatigueOptions, FatigueRun};
use super::fes::{fes_profiles, FesOptions, FesProfiles};
use super::{capacity, output, solve_cycle, CoactOptions, CycleResult, Dataset, FrameStatus};
use crate::record::CoactuationSeries;
use crate::{Error, Result};

/// The fixed stimulation frequency of an intensity profile when none is given (Hz;
/// paper 3 §2.5.2).
pub const DEFAULT_FES_FREQUENCY_HZ: f64 = 30.0;

/// The FES settings of a run as the faces take them: one recruitment for every muscle
/// and the modulation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FesSettings {
    /// Recruitment threshold (mA).
    pub threshold: f64,
    /// Recruitment saturation (mA).
    pub saturation: f64,
    /// Modulate the intensity at this fixed frequency (Hz); `None` with no `intensity`:
    /// [`DEFAULT_FES_FREQUENCY_HZ`].
    pub frequency_hz: Option<f64>,
    /// Modulate the frequency at this fixed intensity (mA).
    pub intensity: Option<f64>,
    /// The highest frequency of a frequency profile (Hz).
    pub max_frequency_hz: f64,
}

impl Default for FesSettings {
    /// The core's default recruitment (20–60 mA), intensity modulated at 30 Hz, at most
    /// 100 Hz when the frequency is modulated.
    fn default() -> Self {
        let r = Hammerstein::<f64>::default().recruitment;
        FesSettings {
            threshold: r.threshold,
            saturation: r.saturation,
            frequency_hz: None,
            intensity: None,
            max_frequency_hz: 100.0,
        }
    }
}

impl FesSettings {
    /// The inversion's options: the core's Hammerstein model with this recruitment, and
    /// an intensity profile at the fixed frequency or a frequency profile at the fixed
    /// intensity. Errors: both a frequency and an intensity given, or a recruitment the
    /// model refuses.
    pub fn options(&self) -> Result<FesOptions> {
        let mut model = Hammerstein::default();
        model.recruitment.threshold = self.threshold;
        model.recruitment.saturation = self.saturation;
        let modulation = match (self.frequency_hz, self.intensity) {
            (Some(_), Some(_)) => {
                return Err(Error::Inversion(
                    "give a fixed frequency (intensity profile) or a fixed intensity \
                     (frequency profile), not both"
                        .into(),
                ))
            }
            (None, Some(intensity)) => Modulation::Frequency {
                intensity,
                max_frequency_hz: self.max_frequency_hz,
            },
            (f, None) => Modulation::Intensity {
                frequency_hz: f.unwrap_or(DEFAULT_FES_FREQUENCY_HZ),
            },
        };
        model
            .validate()
            .map_err(|e| Error::Inversion(format!("FES recruitment: {e}")))?;
        Ok(FesOptions {
            model,
            recruitment: Vec::new(),
            modulation,
            smoothing_half_width: 0,
            limits: None,
        })
    }
}

/// Everything a run needs besides the dataset.
#[derive(Debug, Clone, PartialEq)]
pub struct RunOptions {
    /// Step 2's settings.
    pub coact: CoactOptions,
    /// The FES inversion's settings ([`FesSettings::options`]).
    pub fes: FesOptions,
    /// Repeat the cycle under fatigue; `None`: one unfatigued cycle.
    pub fatigue: Option<FatigueOptions>,
}

impl RunOptions {
    /// Checks the options against the dataset (before anything is solved or written).
    pub fn validate(&self, data: &Dataset) -> Result<()> {
        self.coact.validate(data.joints.len())
    }
}

/// The summary of a run ([`CoactRun::summary`]); serialised as the summary file.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
#[serde(untagged)]
pub enum RunSummary {
    /// `summary.json`.
    Cycle(output::CycleSummary),
    /// `fatigue_summary.json`.
    Fatigue(output::FatigueSummary),
}

/// The result of [`run`].
#[derive(Debug, Clone, PartialEq)]
pub enum CoactRun {
    /// One unfatigued cycle.
    Cycle {
        /// Step 2 over the cycle.
        result: CycleResult,
        /// The activations' FES profiles.
        fes: FesProfiles,
    },
    /// The cycle repeated under fatigue.
    Fatigue {
        /// Step 2 over every cycle.
        run: FatigueRun,
        /// The activations' FES profiles over the whole run.
        fes: FesProfiles,
        /// The net moments of each global frame, its cycle's frame (N·m),
        /// `[joint][frame]`.
        moment_nm: Vec<Vec<f64>>,
    },
}

/// Runs steps 1 and 2 (one cycle, or repeated under fatigue) and the FES inversion.
pub fn run(data: &Dataset, opts: &RunOptions) -> Result<CoactRun> {
    opts.validate(data)?;
    let cap = capacity(data);
    match &opts.fatigue {
        None => {
            let result = solve_cycle(data, &cap, &opts.coact)?;
            let fes = fes_profiles(&result.muscles, &result.t_s, &result.activation, &opts.fes)?;
            Ok(CoactRun::Cycle { result, fes })
        }
        Some(f) => {
            let run = solve_fatigue(data, &cap, &opts.coact, f)?;
            let fes = fes_profiles(&run.muscles, &run.t_s, &run.activation, &opts.fes)?;
            let per = run.frames_per_cycle.max(1);
            let moment_nm = data
                .gait
                .moment_nm
                .iter()
                .map(|m| (0..run.t_s.len()).map(|k| m[k % per]).collect())
                .collect();
            Ok(CoactRun::Fatigue {
                run,
                fes,
                moment_nm,
            })
        }
    }
}

impl CoactRun {
    /// The FES profiles.
    pub fn fes(&self) -> &FesProfiles {
        match self {
            CoactRun::Cycle { fes, .. } | CoactRun::Fatigue { fes, .. } => fes,
        }
    }

    /// The status of every frame (every global frame of a fatigue run).
    pub fn status(&self) -> &[FrameStatus] {
        match self {
            CoactRun::Cycle { result, .. } => &result.status,
            CoactRun::Fatigue { run, .. } => &run.status,
        }
    }

    /// The frames without a solution, in order.
    pub fn unsolved(&self) -> Vec<usize> {
        let s = self.status();
        (0..s.len()).filter(|&i| !s[i].is_solved()).collect()
    }

    /// The run as series (for [`crate::record::record_coactuation`]).
    pub fn series(&self) -> CoactuationSeries<'_> {
        match self {
            CoactRun::Cycle { result: r, fes } => CoactuationSeries {
                joints: &r.joints,
                muscles: &r.muscles,
                t_s: &r.t_s,
                status: &r.status,
                moment_nm: &r.moment_nm,
                orthosis_nm: &r.orthosis_nm,
                muscle_torque_nm: &r.muscle_torque_nm,
                activation: &r.activation,
                force_n: &r.force_n,
                psi: None,
                fes: Some(fes),
            },
            CoactRun::Fatigue {
                run,
                fes,
                moment_nm,
            } => CoactuationSeries {
                joints: &run.joints,
                muscles: &run.muscles,
                t_s: &run.t_s,
                status: &run.status,
                moment_nm,
                orthosis_nm: &run.orthosis_nm,
                muscle_torque_nm: &run.muscle_torque_nm,
                activation: &run.activation,
                force_n: &run.force_n,
                psi: Some(&run.psi),
                fes: Some(fes),
            },
        }
    }

    /// The summary (as `summary.json` or `fatigue_summary.json` hold it).
    pub fn summary(&self, opts: &CoactOptions) -> RunSummary {
        match self {
            CoactRun::Cycle { result, fes } => {
                RunSummary::Cycle(output::cycle_summary(result, opts, Some(fes)))
            }
            CoactRun::Fatigue { run, .. } => {
                RunSummary::Fatigue(output::fatigue_summary(run, opts))
            }
        }
    }

    /// Writes the run's tables and summary into `dir` (which must exist;
    /// [`output::write_cycle`], [`output::write_fatigue`]).
    pub fn write(&self, dir: &std::path::Path, opts: &CoactOptions) -> Result<()> {
        match self {
            CoactRun::Cycle { result, fes } => output::write_cycle(dir, result, opts, Some(fes)),
            CoactRun::Fatigue { run, fes, .. } => output::write_fatigue(dir, run, opts, Some(fes)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fes_settings_make_the_inversion_options() {
        let d = FesSettings::default().options().unwrap();
        assert_eq!(
            d.modulation,
            Modulation::Intensity {
                frequency_hz: DEFAULT_FES_FREQUENCY_HZ
            }
        );
        assert_eq!(d, FesOptions::default());
        let f = FesSettings {
            intensity: Some(40.0),
            max_frequency_hz: 80.0,
            ..Default::default()
        }
        .options()
        .unwrap();
        assert_eq!(
            f.modulation,
            Modulation::Frequency {
                intensity: 40.0,
                max_frequency_hz: 80.0
            }
        );
        let both = FesSettings {
            frequency_hz: Some(20.0),
            intensity: Some(40.0),
            ..Default::default()
        };
        assert!(both.options().unwrap_err().to_string().contains("not both"));
        let bad = FesSettings {
            threshold: 70.0,
            ..Default::default()
        };
        let e = bad.options().unwrap_err().to_string();
        assert!(e.contains("FES recruitment"), "{e}");
    }
}
