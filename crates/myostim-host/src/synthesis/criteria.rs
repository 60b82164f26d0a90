//! The criteria of paper 1 §2.2.3 (eqs. 15–17) and §3.2 (eq. 19), computed from a
//! simulated [`Trajectory`] (docs/models.md M5).
//!
//! Integrals are left-rectangle sums over the trajectory's rows (1 ms apart in a
//! synthesis report), each row's value held until the next row.
//!
//! * `E_art = (1/t_end)·∫ |(Fh·r2 − Fq·r1)·θ̇| dt` (W; θ̇ in rad/s): the mean absolute
//!   mechanical power of the net muscular torque.
//! * `E_mus = (1/t_end)·∫ αq² + αh² dt` (dimensionless): α is the recruitment the
//!   pattern commands (0 while a channel delivers no pulses).
//! * `R_co(t) = 1 − |Th − Tq|/(Th + Tq)` (0–1). Where neither muscle pulls
//!   (`Th + Tq` below [`R_CO_MIN_TORQUE_N_M`]) there is no co-contraction: R_co = 0.
//!   Its mean is the time average over the whole movement.
//! * `NRMSD = rms(θ − θref)/|max θref − min θref|·100 %`.

use crate::simulate::Trajectory;

use super::reference::Reference;

/// Below this summed torque (N·m) R_co is taken as 0 (no muscle pulls).
pub const R_CO_MIN_TORQUE_N_M: f64 = 1e-3;

/// The criteria of one synthesised movement.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Criteria {
    /// E_art (W), eq. 15.
    pub e_art_w: f64,
    /// E_mus (dimensionless), eq. 16.
    pub e_mus: f64,
    /// Time average of R_co (0–1), eq. 17.
    pub mean_r_co: f64,
    /// Peak of R_co (0–1).
    pub max_r_co: f64,
    /// NRMSD against the reference (%), eq. 19; `None` without a reference.
    pub nrmsd_percent: Option<f64>,
    /// RMS tracking error (degrees); `None` without a reference.
    pub rms_error_deg: Option<f64>,
    /// Final knee flexion (degrees).
    pub final_angle_deg: f64,
    /// Final knee flexion velocity (degrees/s).
    pub final_velocity_deg_s: f64,
    /// Smallest and largest flexion reached (degrees).
    pub angle_range_deg: (f64, f64),
    /// Largest |velocity| reached (degrees/s).
    pub max_speed_deg_s: f64,
}

/// R_co at one instant from the two torques (N·m, ≥ 0).
pub fn r_co(t_h: f64, t_q: f64) -> f64 {
    let sum = t_h + t_q;
    if sum < R_CO_MIN_TORQUE_N_M {
        0.0
    } else {
        1.0 - (t_h - t_q).abs() / sum
    }
}

/// R_co at every row of the trajectory.
pub fn r_co_series(traj: &Trajectory) -> Vec<f64> {
    traj.hamstrings
        .torque_n_m
        .iter()
        .zip(&traj.quadriceps.torque_n_m)
        .map(|(&h, &q)| r_co(h.max(0.0), q.max(0.0)))
        .collect()
}

/// Every criterion of `traj`; `reference` (if any) gives NRMSD and the RMS error.
pub fn criteria(traj: &Trajectory, reference: Option<&Reference>) -> Criteria {
    let n = traj.t_s.len();
    let t_end = traj.t_s.last().copied().unwrap_or(0.0) - traj.t_s.first().copied().unwrap_or(0.0);
    let rco = r_co_series(traj);
    let mut e_art = 0.0;
    let mut e_mus = 0.0;
    let mut r_sum = 0.0;
    for (i, r) in rco.iter().enumerate().take(n.saturating_sub(1)) {
        let dt = traj.t_s[i + 1] - traj.t_s[i];
        let net = traj.hamstrings.torque_n_m[i] - traj.quadriceps.torque_n_m[i];
        let w = traj.knee_velocity_deg_s[i].to_radians();
        e_art += (net * w).abs() * dt;
        let (aq, ah) = (
            traj.quadriceps.recruitment[i],
            traj.hamstrings.recruitment[i],
        );
        e_mus += (aq * aq + ah * ah) * dt;
        r_sum += r * dt;
    }
    let per = |x: f64| if t_end > 0.0 { x / t_end } else { 0.0 };
    let (nrmsd, rms) = match reference {
        Some(r) if n > 0 => {
            let mut se = 0.0;
            let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
            for (t, a) in traj.t_s.iter().zip(&traj.knee_flexion_deg) {
                let ar = r.angle_at(*t);
                se += (a - ar) * (a - ar);
                lo = lo.min(ar);
                hi = hi.max(ar);
            }
            let rms = (se / n as f64).sqrt();
            let span = (hi - lo).abs();
            (
                Some(if span > 0.0 {
                    rms / span * 100.0
                } else {
                    f64::NAN
                }),
                Some(rms),
            )
        }
        _ => (None, None),
    };
    let s = traj.summary();
    Criteria {
        e_art_w: per(e_art),
        e_mus: per(e_mus),
        mean_r_co: per(r_sum),
        max_r_co: rco.iter().copied().fold(0.0, f64::max),
        nrmsd_percent: nrmsd,
        rms_error_deg: rms,
        final_angle_deg: s.final_angle_deg,
        final_velocity_deg_s: traj.knee_velocity_deg_s.last().copied().unwrap_or(f64::NAN),
        angle_range_deg: (s.min_angle_deg, s.max_angle_deg),
        max_speed_deg_s: traj
            .knee_velocity_deg_s
            .iter()
            .fold(0.0, |m: f64, v| m.max(v.abs())),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn r_co_is_one_for_equal_torques_and_zero_for_one_muscle() {
        assert_eq!(r_co(2.0, 2.0), 1.0);
        assert_eq!(r_co(0.0, 3.0), 0.0);
        assert!((r_co(1.0, 3.0) - 0.5).abs() < 1e-15);
        assert_eq!(r_co(0.0, 0.0), 0.0);
    }

    #[test]
    fn criteria_of_a_hand_made_trajectory() {
        // Two rows 1 s apart; values of the first row held over the interval.
        let mut t = Trajectory {
            t_s: vec![0.0, 1.0],
            knee_flexion_deg: vec![90.0, 80.0],
            knee_velocity_deg_s: vec![-(1.0f64).to_degrees(), 0.0],
            ..Default::default()
        };
        t.quadriceps.torque_n_m = vec![3.0, 0.0];
        t.hamstrings.torque_n_m = vec![1.0, 0.0];
        t.quadriceps.recruitment = vec![0.5, 0.0];
        t.hamstrings.recruitment = vec![0.1, 0.0];
        t.quadriceps.force_n = vec![0.0; 2];
        t.hamstrings.force_n = vec![0.0; 2];
        let c = criteria(&t, None);
        assert!((c.e_art_w - 2.0).abs() < 1e-12, "{c:?}"); // |(1 − 3)·(−1 rad/s)|
        assert!((c.e_mus - 0.26).abs() < 1e-12);
        assert!((c.mean_r_co - 0.5).abs() < 1e-12);
        assert!(c.nrmsd_percent.is_none());
    }
}
