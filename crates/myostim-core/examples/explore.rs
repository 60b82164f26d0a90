use myostim_core::knee::*;
use myostim_core::pattern::*;
use myostim_core::units::*;
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let which = args.get(1).map(|s| s.as_str()).unwrap_or("q");
    let p = KneeParams::<f64>::default();
    let mut samples = vec![];
    // ramp 0..1 s in 10 steps to 420, hold to 3 s, off after
    for i in 0..10 {
        samples.push(Sample {
            start: Micros(i * 100_000),
            pulse_width: PulseWidth::new(42.0 * (i as f64 + 1.0)).unwrap(),
            amplitude: Current::new(40.0).unwrap(),
            frequency: Frequency::new(20.0).unwrap(),
        });
    }
    samples.push(Sample {
        start: Micros(3_000_000),
        pulse_width: PulseWidth::new(0.0).unwrap(),
        amplitude: Current::new(40.0).unwrap(),
        frequency: Frequency::new(20.0).unwrap(),
    });
    let ch = [Channel { samples: &samples }];
    let pat = Pattern {
        channels: &ch,
        end: Micros(5_000_000),
    };
    let inputs = if which == "q" {
        MuscleInputs {
            quadriceps: Some(0),
            hamstrings: None,
        }
    } else {
        MuscleInputs {
            quadriceps: None,
            hamstrings: Some(0),
        }
    };
    let stats = simulate(
        &p,
        &pat,
        inputs,
        &SimConfig::default(),
        Micros(5_000_000),
        100,
        |o| {
            println!(
                "{:.2} th={:.1} thd={:.1} Fq={:.1} aq={:.3} Kq={:.0} eq={:.3} Fh={:.1} eh={:.3}",
                o.t.0 as f64 * 1e-6,
                o.theta.to_degrees(),
                o.theta_dot.to_degrees(),
                o.quadriceps.force,
                o.quadriceps.recruitment,
                o.quadriceps.stiffness,
                o.quadriceps.ce_strain,
                o.hamstrings.force,
                o.hamstrings.ce_strain
            );
        },
    )
    .unwrap();
    println!("{stats:?}");
}
