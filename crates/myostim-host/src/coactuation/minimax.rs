//! The fast path for CF4: an exact dual pair search for one frame's minimax LP.
//!
//! CF4 (paper 3 eq. 9) in epigraph form, with three torque-equality rows:
//!
//! ```text
//! min s   s.t.   Σ_i A_i·x_i = b,   l_i ≤ x_i ≤ u_i,   w_i·|x_i| ≤ s
//! ```
//!
//! with `x = [a, To]`, `A_i ∈ R³` the column of x_i (`r_jk·c_j` for a muscle, `e_k`
//! for orthosis torque k), `b` the net moments less the unscaled passive torque
//! (N·m), `w_i ≥ 0` the effort per unit of x_i (`c_j/max_t c_j` for an activation,
//! `1/To,max,k` per N·m for a torque; 0 = no tie) and `l_i ≤ 0 ≤ u_i`.
//!
//! **Duality.** For a fixed s each x_i lies in `[max(l_i, −s/w_i), min(u_i, s/w_i)]`,
//! so `A·x` spans a zonotope Z(s) whose support function in a direction λ ∈ R³ is
//! `F_λ(s) = Σ_i |β_i|·min(c_i, s/w_i)`, with `β_i = λᵀA_i` and `c_i = u_i` if β_i > 0,
//! `−l_i` if β_i < 0. b ∈ Z(s) iff `λᵀb ≤ F_λ(s)` for every λ, so the optimum is
//! `s* = max_λ s(λ)`, where `s(λ)` solves the monotone piecewise-linear equation
//! `F_λ(s) = λᵀb`. In 3 dimensions the maximiser is (away from degeneracy) the normal
//! of two columns, `λ = ±A_p × A_q`: a *pair* (p, q) takes the place of a simplex
//! basis. For a pair:
//!
//! * every other x_i sits at the bound of the sign of β_i, `sign(β_i)·min(c_i, s/w_i)`
//!   (0 when β_i = 0), with s from `F_λ(s) = λᵀb` (a few Newton steps on a concave
//!   piecewise-linear function, exact once in the right piece);
//! * x_p, x_q solve the two remaining equations (b minus the others lies in their span
//!   by construction of s), in closed form with cross products.
//!
//! **Certificate.** λ scaled so that the tied multipliers sum to 1 is dual feasible with
//! dual value s (every λ is: the box gives each multiplier a sign), and the point above
//! is complementary to it. So if x_p and x_q lie within their bounds at s (to 1e-9 of
//! their range), the point is optimal: primal and dual values are equal. If
//! `λᵀb > Σ_i |β_i|·c_i` (the largest torque the full box can make along λ̂ falls short
//! of the net moment's component by more than [`INFEASIBLE_NM`] N·m) no activations
//! and bounded motor torques can meet the equality: the frame is certified infeasible
//! (a Farkas certificate; the basics do not enter, their β is 0).
//!
//! **Search.** Every pair's s is a lower bound on s*. Starting from the previous frame's
//! optimal pair (successive gait frames differ little), a basic out of its bounds is
//! replaced by the column that gives the largest s (a dual simplex step with a full
//! search over entering columns), until the certificate holds. The value rises strictly,
//! so no pair repeats; after [`MAX_PIVOTS`] steps, or when no replacement raises s (a
//! degenerate optimum that is not a pair vertex), the frame goes to Clarabel.

use super::dense::{DualNewton, SeparableQp};

/// Pivots before giving up (the caller then runs Clarabel).
pub const MAX_PIVOTS: u32 = 40;

/// A frame is certified infeasible when the torque the full box can make along the
/// certificate's unit direction falls short of the net moment's component by more
/// than this (N·m): no point meets the torque equality to within it.
pub const INFEASIBLE_NM: f64 = 1e-7;

/// One problem in the form above. `cols[i*3 + k]` is A_ki.
#[derive(Debug)]
pub struct MinimaxLp<'a> {
    pub cols: &'a [f64],
    pub b: &'a [f64],
    pub lower: &'a [f64],
    pub upper: &'a [f64],
    pub weight: &'a [f64],
}

/// How the fast path ended on one frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Outcome {
    /// Optimal: the point is in the caller's buffer, `s` its largest effort.
    Optimal { s: f64, pivots: u32 },
    /// Certified infeasible (Farkas direction).
    Infeasible { pivots: u32 },
    /// Not certified: the caller falls back to Clarabel.
    Unknown,
}

/// A pair's evaluation.
enum Eval {
    /// s for the pair.
    Value(f64),
    /// Its direction certifies infeasibility.
    Infeasible,
    /// Parallel columns, or an ambiguous direction.
    Invalid,
}

/// The pair search with its warm start and work buffers.
#[derive(Debug, Clone)]
pub struct PairSearch {
    /// The last optimal pair and its s (warm start).
    pair: Option<(usize, usize)>,
    s: f64,
    /// Variables that can move and have a non-zero column.
    active: Vec<usize>,
    cap: Vec<f64>,
    slope: Vec<f64>,
    /// The recovery of a degenerate pair's point (see [`PairSearch::recover`]).
    plane: DualNewton,
    zero: Vec<usize>,
    z_h: Vec<f64>,
    z_cols: Vec<f64>,
    z_lower: Vec<f64>,
    z_upper: Vec<f64>,
    z_x: Vec<f64>,
}

fn col<'a>(lp: &MinimaxLp<'a>, i: usize) -> [f64; 3] {
    [lp.cols[3 * i], lp.cols[3 * i + 1], lp.cols[3 * i + 2]]
}

/// x_i's range at largest effort s: its bounds, and `w_i·|x_i| ≤ s` if tied.
fn range_at(lp: &MinimaxLp<'_>, i: usize, s: f64) -> (f64, f64) {
    let w = lp.weight[i];
    if w > 0.0 {
        (lp.lower[i].max(-s / w), lp.upper[i].min(s / w))
    } else {
        (lp.lower[i], lp.upper[i])
    }
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

impl Default for PairSearch {
    fn default() -> Self {
        Self::new()
    }
}

impl PairSearch {
    /// A search without a warm start.
    pub fn new() -> Self {
        PairSearch {
            pair: None,
            s: 0.0,
            active: Vec::new(),
            cap: Vec::new(),
            slope: Vec::new(),
            plane: DualNewton::new(2),
            zero: Vec::new(),
            z_h: Vec::new(),
            z_cols: Vec::new(),
            z_lower: Vec::new(),
            z_upper: Vec::new(),
            z_x: Vec::new(),
        }
    }

    /// Solves `lp` into `x` (all variables). Only 3 rows are supported; anything the
    /// method does not cover (a fixed variable at a non-zero value, a bound of the wrong
    /// sign, non-finite data) returns [`Outcome::Unknown`].
    pub fn solve(&mut self, lp: &MinimaxLp<'_>, x: &mut [f64]) -> Outcome {
        let n = lp.lower.len();
        if lp.b.len() != 3 || lp.cols.len() != 3 * n || x.len() != n {
            return Outcome::Unknown;
        }
        self.active.clear();
        for i in 0..n {
            let (l, u, w) = (lp.lower[i], lp.upper[i], lp.weight[i]);
            let a = col(lp, i);
            let ok = l <= 0.0
                && u >= 0.0
                && l.is_finite()
                && u.is_finite()
                && w >= 0.0
                && w.is_finite()
                && a.iter().all(|v| v.is_finite());
            if !ok {
                return Outcome::Unknown;
            }
            if l < u && a.iter().any(|v| *v != 0.0) {
                self.active.push(i);
            }
        }
        if !lp.b.iter().all(|v| v.is_finite()) {
            return Outcome::Unknown;
        }
        self.cap.resize(n, 0.0);
        self.slope.resize(n, 0.0);
        // The start: the warm pair if still usable, else the first usable pair with
        // the largest value among pairs of the first active column.
        let mut pivots = 0u32;
        let mut current: Option<((usize, usize), f64)> = None;
        if let Some((p, q)) = self.pair {
            if self.active.contains(&p) && self.active.contains(&q) {
                match self.value(lp, p, q, self.s) {
                    Eval::Value(s) => current = Some(((p, q), s)),
                    Eval::Infeasible => return Outcome::Infeasible { pivots },
                    Eval::Invalid => {}
                }
            }
        }
        if current.is_none() {
            let Some(&p) = self.active.first() else {
                return Outcome::Unknown;
            };
            match self.best_partner(lp, p, None, f64::NEG_INFINITY) {
                Partner::Found(q, s) => current = Some(((p, q), s)),
                Partner::Infeasible => return Outcome::Infeasible { pivots },
                Partner::None => return Outcome::Unknown,
            }
        }
        let Some(((mut p, mut q), mut s)) = current else {
            return Outcome::Unknown;
        };
        loop {
            let Some((vp, vq)) = self.point(lp, p, q, s, x) else {
                return Outcome::Unknown;
            };
            if (vp <= 0.0 && vq <= 0.0) || self.recover(lp, p, q, s, x) {
                self.pair = Some((p, q));
                self.s = s;
                return Outcome::Optimal { s, pivots };
            }
            if pivots >= MAX_PIVOTS {
                return Outcome::Unknown;
            }
            pivots += 1;
            // The worse basic leaves first; if no partner of the other one raises s,
            // try the other way round.
            let order = if vp >= vq {
                [(q, p), (p, q)]
            } else {
                [(p, q), (q, p)]
            };
            let mut moved = false;
            for (stay, leave) in order {
                match self.best_partner(lp, stay, Some(leave), s) {
                    Partner::Found(r, v) => {
                        (p, q, s) = (stay, r, v);
                        moved = true;
                        break;
                    }
                    Partner::Infeasible => return Outcome::Infeasible { pivots },
                    Partner::None => {}
                }
            }
            if !moved {
                // A degenerate λ (more columns than p and q normal to it, left by
                // `recover` in `zero`): the improving edges may turn about any of those
                // columns. One try per direction (parallel columns give the same edge).
                let mut best: Option<(usize, usize, f64)> = None;
                for zi in 0..self.zero.len() {
                    let z = self.zero[zi];
                    let az = col(lp, z);
                    let seen = self.zero[..zi].iter().chain([p, q].iter()).any(|&y| {
                        let c = cross(az, col(lp, y));
                        dot(c, c) <= 1e-24 * dot(az, az) * dot(col(lp, y), col(lp, y))
                    });
                    if seen {
                        continue;
                    }
                    let floor = best.map_or(s, |b| b.2);
                    match self.best_partner(lp, z, None, floor) {
                        Partner::Found(r, v) => best = Some((z, r, v)),
                        Partner::Infeasible => return Outcome::Infeasible { pivots },
                        Partner::None => {}
                    }
                }
                match best {
                    Some((z, r, v)) => (p, q, s) = (z, r, v),
                    None => {
                        return Outcome::Unknown;
                    }
                }
            }
        }
    }

    /// The partner r of `stay` (r ≠ `stay`, `leave`) with the largest s above `floor`
    /// (strictly, by a relative 1e-12).
    fn best_partner(
        &mut self,
        lp: &MinimaxLp<'_>,
        stay: usize,
        leave: Option<usize>,
        floor: f64,
    ) -> Partner {
        let mut best: Option<(usize, f64)> = None;
        let bar = if floor.is_finite() {
            floor + 1e-12 * (1.0 + floor.abs())
        } else {
            floor
        };
        for idx in 0..self.active.len() {
            let r = self.active[idx];
            if r == stay || Some(r) == leave {
                continue;
            }
            let start = best.map_or(self.s, |b| b.1);
            match self.value(lp, stay, r, start) {
                Eval::Value(v) => {
                    if v > bar && best.is_none_or(|b| v > b.1) {
                        best = Some((r, v));
                    }
                }
                Eval::Infeasible => return Partner::Infeasible,
                Eval::Invalid => {}
            }
        }
        match best {
            Some((r, v)) => Partner::Found(r, v),
            None => Partner::None,
        }
    }

    /// s for the pair (p, q), Newton on `F(s) = λᵀb` started from `s0`.
    fn value(&mut self, lp: &MinimaxLp<'_>, p: usize, q: usize, s0: f64) -> Eval {
        let (ap, aq) = (col(lp, p), col(lp, q));
        let mut nv = cross(ap, aq);
        let nn = dot(nv, nv);
        if !(nn > 1e-24 * dot(ap, ap) * dot(aq, aq)) {
            return Eval::Invalid;
        }
        let b = [lp.b[0], lp.b[1], lp.b[2]];
        let mut r = dot(nv, b);
        if r < 0.0 {
            nv = [-nv[0], -nv[1], -nv[2]];
            r = -r;
        }
        let mut fmax = 0.0;
        let mut smax = 0.0f64;
        let mut scale = r;
        for &i in &self.active {
            if i == p || i == q {
                self.cap[i] = 0.0;
                self.slope[i] = 0.0;
                continue;
            }
            let beta = dot(nv, col(lp, i));
            let c = if beta > 0.0 {
                lp.upper[i]
            } else {
                -lp.lower[i]
            };
            let cap = beta.abs() * c;
            self.cap[i] = cap;
            fmax += cap;
            scale += cap;
            let w = lp.weight[i];
            // slope = |β|/w; a variable without a tie always contributes its cap.
            self.slope[i] = if w > 0.0 {
                smax = smax.max(c * w);
                beta.abs() / w
            } else {
                f64::INFINITY
            };
        }
        let norm = nn.sqrt();
        if r - fmax > INFEASIBLE_NM * norm {
            return Eval::Infeasible;
        }
        if !(r < fmax - 1e-12 * scale) {
            // b at (or within rounding of) the edge of what the box can make along
            // this direction: not decided here.
            return Eval::Invalid;
        }
        // F is concave, increasing, piecewise linear: Newton from any start lands
        // at or below the root after one step from above and then climbs to it,
        // exact once inside the root's piece.
        let mut s = s0.clamp(0.0, smax);
        for _ in 0..self.active.len() + 4 {
            let (mut f, mut right, mut left) = (0.0, 0.0, 0.0);
            for &i in &self.active {
                let (cap, sl) = (self.cap[i], self.slope[i]);
                if cap == 0.0 {
                    continue;
                }
                if sl.is_infinite() {
                    f += cap;
                    continue;
                }
                let lin = sl * s;
                if lin < cap {
                    f += lin;
                    right += sl;
                    left += sl;
                } else {
                    f += cap;
                    if lin == cap {
                        left += sl;
                    }
                }
            }
            let d = r - f;
            if d.abs() <= 1e-14 * scale {
                return Eval::Value(s);
            }
            let g = if d > 0.0 { right } else { left };
            if !(g > 0.0 && g.is_finite()) {
                return Eval::Invalid;
            }
            s = (s + d / g).clamp(0.0, smax);
        }
        Eval::Invalid
    }

    /// The point of pair (p, q) at s into `x`; returns the two basics' bound
    /// violations less their tolerance (≤ 0 when within), or `None` if not finite.
    fn point(
        &self,
        lp: &MinimaxLp<'_>,
        p: usize,
        q: usize,
        s: f64,
        x: &mut [f64],
    ) -> Option<(f64, f64)> {
        let (ap, aq) = (col(lp, p), col(lp, q));
        let n0 = cross(ap, aq);
        let nn = dot(n0, n0);
        let b = [lp.b[0], lp.b[1], lp.b[2]];
        let sign = if dot(n0, b) < 0.0 { -1.0 } else { 1.0 };
        x.iter_mut().for_each(|v| *v = 0.0);
        let mut rest = b;
        for &i in &self.active {
            if i == p || i == q {
                continue;
            }
            let a = col(lp, i);
            let beta = sign * dot(n0, a);
            let (lo, hi) = range_at(lp, i, s);
            let xi = if beta > 0.0 {
                hi
            } else if beta < 0.0 {
                lo
            } else {
                0.0
            };
            x[i] = xi;
            for k in 0..3 {
                rest[k] -= a[k] * xi;
            }
        }
        let xp = dot(cross(rest, aq), n0) / nn;
        let xq = dot(cross(ap, rest), n0) / nn;
        if !(xp.is_finite() && xq.is_finite()) {
            return None;
        }
        let viol = |i: usize, v: f64, x: &mut [f64]| {
            let (lo, hi) = range_at(lp, i, s);
            let tol = 1e-9 * (lp.upper[i] - lp.lower[i]);
            x[i] = v.clamp(lo, hi);
            (lo - v).max(v - hi) - tol
        };
        let vp = viol(p, xp, x);
        let vq = viol(q, xq, x);
        Some((vp, vq))
    }
}

impl PairSearch {
    /// A degenerate pair: besides p and q, other columns lie in the plane normal to λ
    /// (β = 0: columns parallel to A_p or A_q, as the single-joint muscles are to their
    /// joint's motor column, or coplanar with them). Those are free too, so the two
    /// equations in the plane are shared among all of them: a feasibility problem in
    /// their bounds at s, solved by the dual Newton method on 2 rows (any positive
    /// weights; certified by its equality residual). The others stay at the bounds
    /// `point` put them at. True, with the point in `x`, when it succeeds.
    fn recover(&mut self, lp: &MinimaxLp<'_>, p: usize, q: usize, s: f64, x: &mut [f64]) -> bool {
        let (ap, aq) = (col(lp, p), col(lp, q));
        let n0 = cross(ap, aq);
        let nn = dot(n0, n0).sqrt();
        let pn = dot(ap, ap).sqrt();
        if !(nn > 0.0 && pn > 0.0) {
            return false;
        }
        let lam = [n0[0] / nn, n0[1] / nn, n0[2] / nn];
        let u1 = [ap[0] / pn, ap[1] / pn, ap[2] / pn];
        let u2 = cross(lam, u1);
        self.zero.clear();
        let mut rest = [lp.b[0], lp.b[1], lp.b[2]];
        for &i in &self.active {
            let a = col(lp, i);
            if i == p || i == q || dot(lam, a).abs() <= 1e-12 * dot(a, a).sqrt() {
                self.zero.push(i);
            } else {
                for k in 0..3 {
                    rest[k] -= a[k] * x[i];
                }
            }
        }
        if self.zero.len() <= 2 {
            return false;
        }
        let nz = self.zero.len();
        self.z_h.resize(nz, 0.0);
        self.z_cols.resize(2 * nz, 0.0);
        self.z_lower.resize(nz, 0.0);
        self.z_upper.resize(nz, 0.0);
        self.z_x.resize(nz, 0.0);
        for (z, &i) in self.zero.iter().enumerate() {
            let a = col(lp, i);
            self.z_cols[2 * z] = dot(u1, a);
            self.z_cols[2 * z + 1] = dot(u2, a);
            let (lo, hi) = range_at(lp, i, s);
            self.z_lower[z] = lo;
            self.z_upper[z] = hi;
            let range = lp.upper[i] - lp.lower[i];
            self.z_h[z] = 1.0 / (range * range);
        }
        let b2 = [dot(u1, rest), dot(u2, rest)];
        let qp = SeparableQp {
            h: &self.z_h,
            cols: &self.z_cols,
            b: &b2,
            lower: &self.z_lower,
            upper: &self.z_upper,
        };
        if self.plane.solve(&qp, &mut self.z_x).is_none() {
            return false;
        }
        for (z, &i) in self.zero.iter().enumerate() {
            x[i] = self.z_x[z];
        }
        true
    }
}

enum Partner {
    Found(usize, f64),
    Infeasible,
    None,
}

#[cfg(test)]
mod tests {
    use super::*;

    /// min max(|x0|, |x1|, |x2|, |x3|) s.t. x0 + x3 = 1, x1 + x3 = 1, x2 = 0.5, all in
    /// [−1, 1], weight 1: x3 = 0.5, x0 = x1 = 0.5, s = 0.5.
    #[test]
    fn a_small_minimax_is_solved() {
        let cols = [
            1.0, 0.0, 0.0, //
            0.0, 1.0, 0.0, //
            0.0, 0.0, 1.0, //
            1.0, 1.0, 0.0,
        ];
        let lp = MinimaxLp {
            cols: &cols,
            b: &[1.0, 1.0, 0.5],
            lower: &[-1.0; 4],
            upper: &[1.0; 4],
            weight: &[1.0; 4],
        };
        let mut x = [0.0; 4];
        let out = PairSearch::new().solve(&lp, &mut x);
        let Outcome::Optimal { s, .. } = out else {
            panic!("{out:?}");
        };
        assert!((s - 0.5).abs() < 1e-12, "{s}");
        for (v, e) in x.iter().zip([0.5, 0.5, 0.5, 0.5]) {
            assert!((v - e).abs() < 1e-12, "{x:?}");
        }
    }

    /// A degenerate optimum, as single-joint muscles make it: x0 and x1 (parallel
    /// columns e0 and 2·e0) carry the first row, x0 + 2·x1 = 1.5, so s* = 0.5 with
    /// x0 = x1 = 0.5; λ* = e0, and three columns (e1, e2, e1 + e2) are normal to it, so
    /// the rest is shared among them by `recover`: x2 + x4 = 0.2, x3 + x4 = 0.2.
    #[test]
    fn a_degenerate_pair_is_recovered() {
        let cols = [
            1.0, 0.0, 0.0, //
            2.0, 0.0, 0.0, //
            0.0, 1.0, 0.0, //
            0.0, 0.0, 1.0, //
            0.0, 1.0, 1.0,
        ];
        let lp = MinimaxLp {
            cols: &cols,
            b: &[1.5, 0.2, 0.2],
            lower: &[-1.0; 5],
            upper: &[1.0; 5],
            weight: &[1.0; 5],
        };
        let mut x = [0.0; 5];
        let out = PairSearch::new().solve(&lp, &mut x);
        let Outcome::Optimal { s, .. } = out else {
            panic!("{out:?}");
        };
        assert!((s - 0.5).abs() < 1e-12, "{s}");
        assert!(
            (x[0] - 0.5).abs() < 1e-12 && (x[1] - 0.5).abs() < 1e-12,
            "{x:?}"
        );
        assert!((x[2] + x[4] - 0.2).abs() < 1e-10, "{x:?}");
        assert!((x[3] + x[4] - 0.2).abs() < 1e-10, "{x:?}");
        assert!(x.iter().all(|v| v.abs() <= s + 1e-12), "{x:?}");
    }

    /// x0 = 3 with x0 ∈ [0, 1]: certified infeasible.
    #[test]
    fn an_infeasible_problem_is_certified() {
        let cols = [
            1.0, 0.0, 0.0, //
            0.0, 1.0, 0.0, //
            0.0, 0.0, 1.0,
        ];
        let lp = MinimaxLp {
            cols: &cols,
            b: &[3.0, 0.0, 0.0],
            lower: &[0.0; 3],
            upper: &[1.0; 3],
            weight: &[1.0; 3],
        };
        let mut x = [0.0; 3];
        let out = PairSearch::new().solve(&lp, &mut x);
        assert!(matches!(out, Outcome::Infeasible { .. }), "{out:?}");
    }
}
