//! Properties of the knee model and the pattern over their whole input ranges
//! (proptest; the same properties for f32 and f64).

use myostim_core::knee::{self, KneeParams, MuscleInputs, SimConfig, SimError};
use myostim_core::pattern::{Channel, Pattern, Sample};
use myostim_core::units::{Current, Frequency, Micros, PulseWidth};
use myostim_core::Real;
use myostim_host::pattern::{ChannelArrays, StimPattern};
use proptest::prelude::*;

/// One sample's (duration ms, pulse width µs, amplitude mA, frequency Hz); a quarter of
/// the frequencies are 0 (off) and a tenth of the widths 0.
fn sample_strategy() -> impl Strategy<Value = (u64, f64, f64, f64)> {
    (
        1u64..800,
        prop_oneof![1 => Just(0.0), 9 => 0.0..=420.0f64],
        0.0..=130.0f64,
        prop_oneof![1 => Just(0.0), 3 => 1.0..=100.0f64],
    )
}

fn build<T: Real>(spec: &[(u64, f64, f64, f64)]) -> (Vec<Sample<T>>, Micros) {
    let mut t = 0u64;
    let mut out = Vec::new();
    for &(dur_ms, pw, amp, hz) in spec {
        out.push(Sample {
            start: Micros(t * 1000),
            pulse_width: PulseWidth::new(T::from_f64(pw)).unwrap(),
            amplitude: Current::new(T::from_f64(amp)).unwrap(),
            frequency: Frequency::new(T::from_f64(hz)).unwrap(),
        });
        t += dur_ms;
    }
    (out, Micros(t * 1000))
}

fn check_run<T: Real>(
    q: &[(u64, f64, f64, f64)],
    h: &[(u64, f64, f64, f64)],
    step_us: u64,
) -> Result<(), TestCaseError> {
    let params: KneeParams<T> = KneeParams::default();
    let (qs, qend) = build::<T>(q);
    let (hs, hend) = build::<T>(h);
    let end = qend.min(hend);
    // Trim to the common end: samples starting at or after it are dropped.
    let qs: Vec<_> = qs.into_iter().filter(|s| s.start < end).collect();
    let hs: Vec<_> = hs.into_iter().filter(|s| s.start < end).collect();
    let channels = [Channel::new(&qs), Channel::new(&hs)];
    let pattern = Pattern {
        channels: &channels,
        end,
    };
    let inputs = MuscleInputs {
        quadriceps: Some(0),
        hamstrings: Some(1),
    };
    let config = SimConfig {
        step: Micros(step_us),
        ..SimConfig::default()
    };
    let c1q = params.quadriceps.c1.to_f64();
    let c1h = params.hamstrings.c1.to_f64();
    let mut bad: Option<String> = None;
    let stats = knee::simulate(&params, &pattern, inputs, &config, end, 1, |o| {
        let vals = [
            o.theta.to_f64(),
            o.theta_dot.to_f64(),
            o.quadriceps.force.to_f64(),
            o.hamstrings.force.to_f64(),
            o.quadriceps.ce_strain.to_f64(),
            o.hamstrings.ce_strain.to_f64(),
        ];
        let ok = vals.iter().all(|v| v.is_finite())
            && o.quadriceps.force.to_f64() >= 0.0
            && o.hamstrings.force.to_f64() >= 0.0
            && o.quadriceps.stiffness.to_f64() >= -1e-9
            && o.hamstrings.stiffness.to_f64() >= -1e-9
            && (0.0..=c1q).contains(&o.quadriceps.recruitment.to_f64())
            && (0.0..=c1h).contains(&o.hamstrings.recruitment.to_f64())
            && (0.0..=1.0).contains(&o.quadriceps.pi_c.to_f64())
            && (0.0..=1.0).contains(&o.hamstrings.pi_c.to_f64())
            // Bounded motion: the shank never swings past ±180° of flexion.
            && vals[0].abs() < core::f64::consts::PI;
        if !ok && bad.is_none() {
            bad = Some(format!("{o:?}"));
        }
    })
    .map_err(|e| TestCaseError::fail(format!("simulation failed: {e}")))?;
    prop_assert!(
        bad.is_none(),
        "invariant broken at {}",
        bad.unwrap_or_default()
    );
    prop_assert_eq!(stats.denominator_guards, 0);
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 96, ..ProptestConfig::default() })]

    /// Any valid pattern on both muscles: Fc ≥ 0, Kc ≥ 0, α within [0, c1], Πc within
    /// [0, 1], no NaN, in f64 and f32, at the default and at a coarse step.
    #[test]
    fn simulation_invariants_hold_for_any_pattern(
        q in prop::collection::vec(sample_strategy(), 1..6),
        h in prop::collection::vec(sample_strategy(), 1..6),
        step_us in prop_oneof![Just(1000u64), Just(2500u64), 100u64..4000],
    ) {
        check_run::<f64>(&q, &h, step_us)?;
        check_run::<f32>(&q, &h, step_us)?;
    }

    /// Recruitment over the whole pulse-width range stays within (0, c1] and rises.
    #[test]
    fn recruitment_within_bounds_and_monotone(pw in 0.0..=420.0f64, dpw in 0.0..=10.0f64) {
        let p = KneeParams::<f64>::default();
        for m in [p.quadriceps, p.hamstrings] {
            let a = m.recruitment(PulseWidth::new(pw).unwrap());
            let b = m.recruitment(PulseWidth::new(pw + dpw).unwrap());
            prop_assert!(a > 0.0 && a <= m.c1 && b >= a);
            let a32 = KneeParams::<f32>::default().quadriceps.recruitment(PulseWidth::new(pw as f32).unwrap());
            prop_assert!(a32.is_finite() && (0.0..=0.95).contains(&a32));
        }
    }

    /// Pulse timing: strictly increasing, only inside active samples, each gap exactly
    /// the period of the sample in force at the earlier pulse unless a pause intervened.
    #[test]
    fn pulse_timing_follows_the_samples(spec in prop::collection::vec(sample_strategy(), 1..8)) {
        let (samples, end) = build::<f64>(&spec);
        let ch = Channel::new(&samples);
        let pulses: Vec<_> = ch.pulses(end).collect();
        for w in pulses.windows(2) {
            prop_assert!(w[1].t > w[0].t);
            let s0 = ch.sample_at(w[0].t, end).unwrap();
            let period = s0.frequency.period_us().unwrap();
            prop_assert!(w[1].t.0 >= w[0].t.0 + period);
            let s1 = ch.sample_at(w[1].t, end).unwrap();
            if w[1].t.0 > w[0].t.0 + period {
                // A later pulse only after a pause: it starts its sample.
                prop_assert_eq!(w[1].t, s1.start);
            }
        }
        for p in &pulses {
            let s = ch.sample_at(p.t, end).unwrap();
            prop_assert!(s.is_active());
            prop_assert_eq!(p.pulse_width, s.pulse_width);
            prop_assert!(p.t < end);
        }
    }

    /// The JSON file form round-trips any valid pattern exactly.
    #[test]
    fn pattern_json_round_trips(spec in prop::collection::vec(sample_strategy(), 1..8)) {
        let (samples, end) = build::<f64>(&spec);
        let arrays = ChannelArrays {
            muscle: "quadriceps".into(),
            t_s: samples.iter().map(|s| s.start.0 as f64 * 1e-6).collect(),
            pulse_width_us: samples.iter().map(|s| s.pulse_width.us()).collect(),
            amplitude_ma: samples.iter().map(|s| s.amplitude.ma()).collect(),
            frequency_hz: samples.iter().map(|s| s.frequency.hz()).collect(),
            train: Default::default(),
        };
        let p = StimPattern::from_arrays(end.0 as f64 * 1e-6, vec![arrays]).unwrap();
        prop_assert_eq!(&p.channels[0].samples, &samples);
        prop_assert_eq!(StimPattern::from_json(&p.to_json()).unwrap(), p);
    }

    /// Model parameters anywhere from half to twice their defaults: the run either
    /// completes with finite outputs or stops with a `Diverged` error; it never panics.
    #[test]
    fn perturbed_models_never_panic(scales in prop::collection::vec(0.5..2.0f64, 36)) {
        let base = KneeParams::<f64>::default();
        let names = myostim_host::model::param_names();
        let mut p = base;
        for (name, s) in names.iter().zip(&scales) {
            let v = myostim_host::model::get_param(&p, name).unwrap();
            if let Ok(q) = myostim_host::model::with_param(&p, name, v * s) {
                p = q;
            }
        }
        let samples = build::<f64>(&[(2000, 420.0, 40.0, 20.0)]).0;
        let ch = [Channel::new(&samples), Channel::new(&samples)];
        let pattern = Pattern { channels: &ch, end: Micros(2_000_000) };
        let inputs = MuscleInputs { quadriceps: Some(0), hamstrings: Some(1) };
        let mut finite = true;
        let r = knee::simulate(&p, &pattern, inputs, &SimConfig::default(), Micros(2_000_000), 10, |o| {
            finite &= o.theta.is_finite() && o.quadriceps.force >= 0.0 && o.hamstrings.force >= 0.0;
        });
        match r {
            Ok(_) => prop_assert!(finite),
            Err(SimError::Diverged { .. }) => {}
            Err(e) => prop_assert!(false, "unexpected error {e}"),
        }
    }
}
