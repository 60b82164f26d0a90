//! Golden vectors of the f32 knee model as the firmware runs it (its `--knee` observer):
//! for each pattern of the supervise corpus, in device form (so in the device's `f32`),
//! the default `KneeParams<f32>`, channel 0 on the quadriceps and channel 1 (if any) on
//! the hamstrings, 1 ms steps, the state at 0 and every 100 steps as the firmware logs it
//! (`k,t_us,θ,θ̇,Fq,Fh`, each value the 8 hex digits of its f32 bits). The firmware's QEMU
//! run (`firmware/qemu-test.sh`) must print exactly these lines: the f32 model on the
//! Cortex-M4F is bit-identical to the same f32 code on the host.
//! `MYOSTIM_BLESS=1 cargo test --test firmware_knee_f32` rewrites them deliberately.

use std::fmt::Write;
use std::path::{Path, PathBuf};

use myostim_core::device;
use myostim_core::knee::{KneeParams, KneeSimulator, MuscleInputs, SimConfig};
use myostim_core::pattern::{Channel, Pattern};
use myostim_host::pattern::StimPattern;
use myostim_host::supervise;

fn golden() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("golden")
}

fn cases() -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(golden().join("supervise"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "json"))
        .collect();
    v.sort();
    v
}

fn inputs(channels: usize) -> MuscleInputs {
    MuscleInputs {
        quadriceps: (channels > 0).then_some(0),
        hamstrings: (channels > 1).then_some(1),
    }
}

/// The firmware's observer lines for a pattern, and the f32 angles at every logged time.
fn observer(p: &StimPattern) -> (String, Vec<f32>) {
    let bytes = supervise::encode(p, None).unwrap();
    let dp = device::decode(&bytes).unwrap();
    let channels = dp.core_channels();
    let pattern = Pattern {
        channels: &channels,
        end: dp.end,
    };
    let mut k = KneeSimulator::new(
        &KneeParams::<f32>::default(),
        &pattern,
        inputs(channels.len()),
        &SimConfig::default(),
    )
    .unwrap();
    let mut out = String::new();
    let mut angles = Vec::new();
    let mut line = |k: &KneeSimulator<'_, f32>| {
        let s = k.state();
        writeln!(
            out,
            "k,{},{:08x},{:08x},{:08x},{:08x}",
            k.time().0,
            s.theta.to_bits(),
            s.theta_dot.to_bits(),
            s.quadriceps.f_c.to_bits(),
            s.hamstrings.f_c.to_bits()
        )
        .unwrap();
        angles.push(s.theta);
    };
    line(&k);
    let mut n = 0u64;
    while k.step().unwrap() {
        n += 1;
        if n % 100 == 0 {
            line(&k);
        }
    }
    (out, angles)
}

/// The same run in f64, from the pattern's f64 values: its angle every 100 ms.
fn angles_f64(p: &StimPattern) -> Vec<f64> {
    let samples = p.cast_samples::<f64>();
    let channels: Vec<Channel<'_, f64>> = samples
        .iter()
        .zip(&p.channels)
        .map(|(s, c)| Channel {
            samples: s,
            train: c.train,
        })
        .collect();
    let pattern = Pattern {
        channels: &channels,
        end: p.end,
    };
    let mut k = KneeSimulator::new(
        &KneeParams::<f64>::default(),
        &pattern,
        inputs(channels.len()),
        &SimConfig::default(),
    )
    .unwrap();
    let mut v = vec![k.state().theta];
    let mut n = 0u64;
    while k.step().unwrap() {
        n += 1;
        if n % 100 == 0 {
            v.push(k.state().theta);
        }
    }
    v
}

#[test]
fn f32_knee_observer_matches_its_golden_vectors() {
    let bless = myostim_integration_tests::bless();
    let cases = cases();
    assert!(cases.len() >= 4, "the corpus has {} patterns", cases.len());
    for case in &cases {
        let p = StimPattern::load(case).unwrap();
        let (lines, _) = observer(&p);
        let name = case.file_stem().unwrap().to_string_lossy().into_owned();
        let path = golden()
            .join("firmware")
            .join(format!("{name}.knee_f32.txt"));
        if bless {
            std::fs::write(&path, &lines).unwrap();
            continue;
        }
        let want =
            std::fs::read_to_string(&path).unwrap_or_else(|_| panic!("missing {}", path.display()));
        assert!(
            lines == want,
            "{}: the f32 knee observer differs from its golden vectors",
            path.display()
        );
    }
}

/// The f32 run stays close to the f64 run of the same pattern: within 1e-4 rad (0.006°)
/// at every 100 ms over every pattern of the corpus (f32 rounding of the pattern and
/// of 5 s of 1 ms RK4 steps, the f32 sine within 2 ulp).
#[test]
fn f32_knee_observer_tracks_the_f64_model() {
    for case in cases() {
        let p = StimPattern::load(&case).unwrap();
        let (_, a32) = observer(&p);
        let a64 = angles_f64(&p);
        assert_eq!(a32.len(), a64.len(), "{}", case.display());
        let worst = a32
            .iter()
            .zip(&a64)
            .map(|(&a, &b)| (f64::from(a) - b).abs())
            .fold(0.0, f64::max);
        assert!(worst < 1e-4, "{}: {worst} rad apart", case.display());
        // The model moved (the patterns stimulate): not a trivially equal rest state.
        let moved = a64.iter().map(|&b| (b - a64[0]).abs()).fold(0.0, f64::max);
        assert!(
            moved > 0.05,
            "{}: the knee moved only {moved} rad",
            case.display()
        );
    }
}
