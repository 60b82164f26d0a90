//! Puts `memory.x` where the linker finds it (cortex-m-rt's `link.x` includes it), and
//! writes the built-in demo pattern in device form (`OUT_DIR/demo.bin`, encoded by the
//! core's `device::encode`, as `myostim pattern encode` does): a 20 Hz quadriceps train
//! at 40 mA whose phase width ramps 42 → 420 µs over 0.9 s, off at 3 s, ending at 5 s
//! (tests/golden/supervise/quadriceps_ramp_20hz.json).
use std::{env, fs, path::PathBuf};

use myostim_core::device::{self, DevicePattern};
use myostim_core::pattern::{Channel, Pattern, Sample, TrainShape};
use myostim_core::units::{Current, Frequency, Micros, PulseWidth};

fn demo() -> Result<Vec<u8>, String> {
    let s = |t_ms: u64, pw: f32| -> Result<Sample<f32>, String> {
        Ok(Sample {
            start: Micros(t_ms * 1000),
            pulse_width: PulseWidth::new(pw).map_err(|e| e.to_string())?,
            amplitude: Current::new(40.0).map_err(|e| e.to_string())?,
            frequency: Frequency::new(20.0).map_err(|e| e.to_string())?,
        })
    };
    let mut samples = (0..10u16)
        .map(|k| s(u64::from(k) * 100, 42.0 * f32::from(k + 1)))
        .collect::<Result<Vec<_>, _>>()?;
    samples.push(s(3000, 0.0)?);
    let ch = [Channel {
        samples: &samples,
        train: TrainShape::default(),
    }];
    let p = Pattern {
        channels: &ch,
        end: Micros(5_000_000),
    };
    let dp = DevicePattern::from_pattern(&p, None).map_err(|e| e.to_string())?;
    let mut buf = vec![0u8; 4096];
    let n = device::encode(&dp, &mut buf).map_err(|e| e.to_string())?;
    buf.truncate(n);
    Ok(buf)
}

fn main() -> Result<(), String> {
    let out = PathBuf::from(env::var_os("OUT_DIR").ok_or("OUT_DIR is not set (run by cargo)")?);
    fs::copy("memory.x", out.join("memory.x"))
        .map_err(|e| format!("cannot copy memory.x to {}: {e}", out.display()))?;
    let bytes = demo().map_err(|e| format!("the demo pattern does not encode: {e}"))?;
    fs::write(out.join("demo.bin"), bytes)
        .map_err(|e| format!("cannot write {}: {e}", out.join("demo.bin").display()))?;
    println!("cargo:rustc-link-search={}", out.display());
    println!("cargo:rerun-if-changed=memory.x");
    println!("cargo:rerun-if-changed=build.rs");
    Ok(())
}
