//! Unit tests of the synthesis.

use super::*;
use solver::Problem;

/// The recorded plain run that a later evaluation with derivatives reuses
/// ([`LastRun`]) gives that evaluation exactly (bit for bit) what a fresh one
/// gives, at the same point; at another point it is not used.
#[test]
fn a_reused_plain_run_gives_the_fresh_linearization() {
    let o = SynthesisOptions {
        strategy: Strategy::PointToPoint,
        ..Default::default()
    };
    let setup = CostFunction::new(&KneeParams::default(), &o).unwrap();
    let m = setup.problem.m();
    let x1: Vec<f64> = (0..m).map(|i| 0.1 + 0.02 * (i % 20) as f64).collect();
    let x2: Vec<f64> = x1.iter().map(|v| v + 0.05).collect();
    let same = |a: &Linearization, b: &Linearization| {
        a.r == b.r && a.jr == b.jr && a.h == b.h && a.jh == b.jh && a.g == b.g && a.jg == b.jg
    };
    for (plain_at, jacobian_at) in [(&x1, &x1), (&x1, &x2)] {
        let fresh = setup.problem.clone().evaluate(jacobian_at, true).unwrap();
        assert!(!fresh.jr.is_empty() && !fresh.jg.is_empty());
        let p = setup.problem.clone();
        let plain = p.evaluate(plain_at, false).unwrap();
        assert!(plain.jr.is_empty());
        let reused = p.evaluate(jacobian_at, true).unwrap();
        assert!(
            same(&fresh, &reused),
            "plain run at x1, Jacobian at {}",
            if plain_at == jacobian_at { "x1" } else { "x2" }
        );
        if plain_at == jacobian_at {
            assert!(plain.r == fresh.r && plain.h == fresh.h && plain.g == fresh.g);
        }
    }
}
