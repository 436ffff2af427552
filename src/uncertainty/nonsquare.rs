//! The seed's stability criteria for a non-square additive uncertainty (section "Stability
//! Robustness Against Unstructured Uncertainty"). With the p×m additive Δa (8×3 for Mach
//! 8) and the m×p Q22 = −[I + K Ḡ]⁻¹ K, K = K1 + K2, breaking the loop at the input of Δa
//! gives an m×m loop matrix and breaking it at the output a p×p one, each with its own
//! diagonal scaling:
//!
//!   input  (3a):  inf_{D_in}  sup_{Δa ∈ Δa*} σ̄(D_in Q22 Δa D_in⁻¹)   < 1  ∀ω,
//!                 D_in = diag(1, d1, …, d_{m−1}),  d_i > 0
//!   output (3b):  inf_{D_out} sup_{Δa ∈ Δa*} σ̄(D_out Δa Q22 D_out⁻¹) < 1  ∀ω,
//!                 D_out = diag(1, d1, …, d_{p−1}),  d_i > 0
//!
//! with Δa* = {G^i − Ḡ} the sampled additive set (seed Eq. (5)), per frequency, in the
//! scaled signals of the rest of the analysis. Each criterion is sufficient on its own; the
//! seed: "stability is guaranteed if either of these two criteria is satisfied". What they
//! guarantee is stability for the plants the sampled set stands for: the sup runs over the
//! samples, not over the parameter box, so the certificate is only as good as Δa* is an
//! adequate description of the uncertainty (and it assumes, like every Nyquist argument
//! here, a stable nominal loop and that each G^i has the unstable poles of Ḡ; both are
//! checked and reported by [`nonsquare_criteria_sampled`]).
//!
//! The minimization. With D = e^S, S = diag(0, x), f(x) = max_i σ̄(e^S M_i e^−S) is convex
//! in x (each σ̄(e^S M e^−S) is, and a max of convex functions is convex), nonsmooth where
//! samples tie. We minimize it with BFGS and a weak Wolfe line search, which handles such
//! kinks well in practice (Lewis & Overton, "Nonsmooth optimization via quasi-Newton
//! methods", 2013), followed by compass steps of 8 down to 0.125 in log d and BFGS again
//! (the infimum often needs some d → 0: an output the loop hardly sees, along which f is
//! nearly flat and BFGS stops early), on a working set of the samples near the max,
//! enlarged until no sample outside it exceeds the working max. The gradient of σ̄(D M D⁻¹) with top
//! singular vectors u, v is σ̄·(|u_k|² − |v_k|²) per log d_k. The start is the better of
//! D = I and the previous frequency's D (warm start along fixed-size chunks of the grid, so
//! results do not depend on the number of threads). The returned value is always
//! recomputed as max_i σ̄(D M_i D⁻¹) over every sample at the returned D: a valid upper
//! bound of the infimum and the certificate itself, never less than the lower bound
//! max_i ρ(M_i) (ρ is invariant under the scaling) and never more than the value at D = I.
//!
//! The output matrices Δa Q22 are p×p of rank ≤ m; σ̄ of D Δa Q22 D⁻¹ is computed from
//! the thin QR of D Δa = Q R as σ̄(R Q22 D⁻¹), an m×p matrix, never forming the p×p one.

#![allow(non_snake_case)]

use super::additive::plant_at;
use super::q22::{closed_loop_poles, q22_unstructured, ControllerResponse};
use super::small::{hermitian_top_eigenpair, sub};
use super::{SignalScaling, UncertaintyError};
use crate::linalg::{c64, spectral_radius, CMat, Tolerance};
use crate::model::{FrequencyResponder, ParametricPlant, ResolventWork};
use crate::problem::Controller;
use rayon::prelude::*;
use serde::Serialize;

/// Settings of the D-scaling minimization.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct NonsquareSettings {
    /// frequencies per warm-start chain; chains run in parallel (default 16)
    pub chunk: usize,
    /// BFGS iterations per working set (default 200)
    pub max_iterations: usize,
    /// working-set rounds at most (default 20)
    pub max_rounds: usize,
    /// BFGS stops after 3 consecutive steps that lower the max by less than
    /// `tolerance.bound(max)` (default abs 1e-14, rel 1e-10)
    pub tolerance: Tolerance,
    /// further BFGS + compass passes after the first, while they lower the max (default 2)
    pub restarts: usize,
    /// samples within this fraction of the max join the working set (default 0.5)
    pub working_fraction: f64,
    /// |log d_k| ≤ this: the infimum may need d → 0 or ∞ (a triangular M), and the
    /// search stops at the box instead (default 30, d within e^±30)
    pub max_log_scaling: f64,
}

impl Default for NonsquareSettings {
    fn default() -> Self {
        Self {
            chunk: 16,
            max_iterations: 200,
            max_rounds: 20,
            restarts: 2,
            tolerance: Tolerance::new(1e-14, 1e-10),
            working_fraction: 0.5,
            max_log_scaling: 30.0,
        }
    }
}

/// How the minimization ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ScalingStatus {
    /// no further decrease found (stagnation or a failed line search at a kink)
    Converged,
    /// `max_iterations` or `max_rounds` reached; the value is still a valid bound
    IterationLimit,
    /// every matrix is zero: the value is 0 at D = I
    Zero,
}

/// inf over D of max_i σ̄(D M_i D⁻¹) at one frequency, as computed.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ScaledBound {
    /// max_i σ̄(D M_i D⁻¹) at `d`, recomputed over every sample: the certificate
    pub value: f64,
    /// the diagonal of D, first entry 1
    pub d: Vec<f64>,
    /// max_i σ̄(M_i) (D = I)
    pub unscaled: f64,
    /// index of the sample attaining `value`
    pub argmax: usize,
    pub iterations: usize,
    /// single-sample σ̄ evaluations spent
    pub evaluations: usize,
    pub status: ScalingStatus,
}

/// A family of square matrices A_i(D) = D M_i D⁻¹ whose σ̄ and its gradient in log d can
/// be evaluated per sample.
trait Family: Sync {
    fn samples(&self) -> usize;
    /// size of D
    fn dim(&self) -> usize;
    /// σ̄(D M_i D⁻¹) for d = diag(D); if `grad` is Some, ∂σ̄/∂log d_k for k = 1.. (the
    /// first entry of D is fixed at 1), length dim − 1.
    fn eval(&self, i: usize, d: &[f64], grad: Option<&mut [f64]>, s: &mut Scratch) -> f64;
}

/// Per-thread workspace of the kernels.
#[derive(Default)]
struct Scratch {
    a: Vec<c64>,
    g: Vec<c64>,
    w: Vec<c64>,
    work: Vec<c64>,
    q: Vec<c64>,
    r: Vec<c64>,
    v: Vec<c64>,
}

fn zeros(v: &mut Vec<c64>, n: usize) {
    v.clear();
    v.resize(n, c64::new(0.0, 0.0));
}

fn flat_rows(m: &CMat) -> Vec<c64> {
    let (r, c) = (m.nrows(), m.ncols());
    (0..r * c).map(|x| m[(x / c, x % c)]).collect()
}

/// Square matrices M_i (n×n), row-major.
struct Square {
    n: usize,
    m: Vec<Vec<c64>>,
}

impl Family for Square {
    fn samples(&self) -> usize {
        self.m.len()
    }
    fn dim(&self) -> usize {
        self.n
    }
    fn eval(&self, i: usize, d: &[f64], grad: Option<&mut [f64]>, s: &mut Scratch) -> f64 {
        let n = self.n;
        let m = &self.m[i];
        zeros(&mut s.a, n * n);
        for r in 0..n {
            for c in 0..n {
                s.a[r * n + c] = m[r * n + c] * (d[r] / d[c]);
            }
        }
        // AᴴA, its top eigenvector is the right singular vector v
        zeros(&mut s.g, n * n);
        for r in 0..n {
            for c in r..n {
                let acc: c64 = (0..n).map(|l| s.a[l * n + r].conj() * s.a[l * n + c]).sum();
                s.g[r * n + c] = acc;
                s.g[c * n + r] = acc.conj();
            }
        }
        zeros(&mut s.v, n);
        zeros(&mut s.work, n * n);
        let lam = hermitian_top_eigenpair(&mut s.g, n, &mut s.v, &mut s.work).max(0.0);
        let sigma = lam.sqrt();
        if let Some(g) = grad {
            if sigma == 0.0 {
                g.iter_mut().for_each(|x| *x = 0.0);
            } else {
                // u = A v / σ
                for k in 1..n {
                    let av: c64 = (0..n).map(|l| s.a[k * n + l] * s.v[l]).sum();
                    g[k - 1] = av.norm_sqr() / sigma - sigma * s.v[k].norm_sqr();
                }
            }
        }
        sigma
    }
}

/// A_i = X_i Y with X_i p×m (Δa) and Y m×p (Q22), p ≥ m: σ̄(D X Y D⁻¹) = σ̄(R Y D⁻¹)
/// with D X = Q R (thin QR, Gram–Schmidt applied twice).
struct Factored {
    p: usize,
    m: usize,
    x: Vec<Vec<c64>>,
    y: Vec<c64>,
}

impl Family for Factored {
    fn samples(&self) -> usize {
        self.x.len()
    }
    fn dim(&self) -> usize {
        self.p
    }
    fn eval(&self, i: usize, d: &[f64], grad: Option<&mut [f64]>, s: &mut Scratch) -> f64 {
        let (p, m) = (self.p, self.m);
        let x = &self.x[i];
        // Q (p×m, column-major) ← D X
        zeros(&mut s.q, p * m);
        zeros(&mut s.r, m * m);
        for c in 0..m {
            for r in 0..p {
                s.q[c * p + r] = x[r * m + c] * d[r];
            }
        }
        let norm0: f64 = s.q.iter().map(|z| z.norm_sqr()).sum::<f64>().sqrt();
        for c in 0..m {
            for _pass in 0..2 {
                for k in 0..c {
                    let dot: c64 = (0..p).map(|r| s.q[k * p + r].conj() * s.q[c * p + r]).sum();
                    s.r[k * m + c] += dot;
                    for r in 0..p {
                        let t = s.q[k * p + r];
                        s.q[c * p + r] -= t * dot;
                    }
                }
            }
            let nc: f64 = (0..p)
                .map(|r| s.q[c * p + r].norm_sqr())
                .sum::<f64>()
                .sqrt();
            // a column in the span of the previous ones: drop it (zero Q column, zero R row)
            if nc <= RANK_DROP * norm0 || nc == 0.0 {
                for r in 0..p {
                    s.q[c * p + r] = c64::new(0.0, 0.0);
                }
                s.r[c * m + c] = c64::new(0.0, 0.0);
            } else {
                for r in 0..p {
                    s.q[c * p + r] /= nc;
                }
                s.r[c * m + c] = c64::new(nc, 0.0);
            }
        }
        // C = R Y D⁻¹ (m×p, row-major); R is upper triangular
        zeros(&mut s.a, m * p);
        for r in 0..m {
            for (c, dc) in d.iter().enumerate().take(p) {
                let acc: c64 = (r..m).map(|l| s.r[r * m + l] * self.y[l * p + c]).sum();
                s.a[r * p + c] = acc / *dc;
            }
        }
        // C Cᴴ (m×m): its top eigenvector w is the left singular vector of C
        zeros(&mut s.g, m * m);
        for r in 0..m {
            for c in r..m {
                let acc: c64 = (0..p).map(|l| s.a[r * p + l] * s.a[c * p + l].conj()).sum();
                s.g[r * m + c] = acc;
                s.g[c * m + r] = acc.conj();
            }
        }
        zeros(&mut s.w, m);
        zeros(&mut s.work, m * m);
        let lam = hermitian_top_eigenpair(&mut s.g, m, &mut s.w, &mut s.work).max(0.0);
        let sigma = lam.sqrt();
        if let Some(g) = grad {
            if sigma == 0.0 {
                g.iter_mut().for_each(|x| *x = 0.0);
            } else {
                // u = Q w, v = Cᴴ w / σ
                for k in 1..p {
                    let u: c64 = (0..m).map(|l| s.q[l * p + k] * s.w[l]).sum();
                    let v: c64 = (0..m).map(|l| s.a[l * p + k].conj() * s.w[l]).sum();
                    g[k - 1] = sigma * u.norm_sqr() - v.norm_sqr() / sigma;
                }
            }
        }
        sigma
    }
}

/// A Gram–Schmidt residual below this × ‖D Δa‖_F is a column in the span of the others
/// (D Δa then has lower rank; dropping it leaves σ̄ exact to this relative size).
const RANK_DROP: f64 = 1e-14;

fn scalings(x: &[f64]) -> Vec<f64> {
    std::iter::once(1.0)
        .chain(x.iter().map(|v| v.exp()))
        .collect()
}

/// max over `set` of σ̄ at x with the gradient of the attaining sample.
fn max_over(
    fam: &dyn Family,
    set: &[usize],
    x: &[f64],
    grad: &mut [f64],
    s: &mut Scratch,
    evals: &mut usize,
) -> f64 {
    let d = scalings(x);
    let mut best = f64::NEG_INFINITY;
    let mut best_i = set[0];
    for &i in set {
        let v = fam.eval(i, &d, None, s);
        *evals += 1;
        if v > best {
            best = v;
            best_i = i;
        }
    }
    fam.eval(best_i, &d, Some(grad), s);
    *evals += 1;
    best
}

/// Every sample's σ̄ at x.
fn all_values(fam: &dyn Family, x: &[f64], s: &mut Scratch, evals: &mut usize) -> Vec<f64> {
    let d = scalings(x);
    *evals += fam.samples();
    (0..fam.samples())
        .map(|i| fam.eval(i, &d, None, s))
        .collect()
}

fn argmax(v: &[f64]) -> (usize, f64) {
    let mut k = 0;
    for (i, &x) in v.iter().enumerate() {
        if x > v[k] {
            k = i;
        }
    }
    (k, v[k])
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// BFGS with a weak Wolfe line search on max over `set`, from x. Returns the final x, the
/// iterations, and whether it stopped at the iteration limit.
fn bfgs(
    fam: &dyn Family,
    set: &[usize],
    x0: &[f64],
    st: &NonsquareSettings,
    s: &mut Scratch,
    evals: &mut usize,
) -> (Vec<f64>, usize, bool) {
    let mut obj =
        |x: &[f64], g: &mut [f64], s: &mut Scratch, e: &mut usize| max_over(fam, set, x, g, s, e);
    bfgs_on(&mut obj, x0, st, s, evals)
}

/// Value of the objective at x, its gradient written to the slice.
type Objective<'a> = dyn FnMut(&[f64], &mut [f64], &mut Scratch, &mut usize) -> f64 + 'a;

/// BFGS on a general objective (value and gradient).
fn bfgs_on(
    obj: &mut Objective<'_>,
    x0: &[f64],
    st: &NonsquareSettings,
    s: &mut Scratch,
    evals: &mut usize,
) -> (Vec<f64>, usize, bool) {
    let n = x0.len();
    let inside = |x: &[f64]| x.iter().all(|v| v.abs() <= st.max_log_scaling);
    let mut x = x0.to_vec();
    let mut g = vec![0.0; n];
    let mut f = obj(&x, &mut g, s, evals);
    let mut h: Vec<f64> = (0..n * n)
        .map(|k| if k / n == k % n { 1.0 } else { 0.0 })
        .collect();
    let mut stalls = 0;
    let mut gn = vec![0.0; n];
    for it in 0..st.max_iterations {
        let mut dir: Vec<f64> = (0..n).map(|i| -dot(&h[i * n..(i + 1) * n], &g)).collect();
        let mut slope = dot(&g, &dir);
        if slope >= 0.0 {
            h.iter_mut()
                .enumerate()
                .for_each(|(k, v)| *v = if k / n == k % n { 1.0 } else { 0.0 });
            dir = g.iter().map(|v| -v).collect();
            slope = dot(&g, &dir);
        }
        if slope >= 0.0 || !slope.is_finite() {
            return (x, it, false);
        }
        // weak Wolfe: f(x + t d) ≤ f + c1 t g·d and g(x + t d)·d ≥ c2 g·d
        let (c1, c2) = (1e-4, 0.9);
        let (mut lo, mut hi, mut t) = (0.0_f64, f64::INFINITY, 1.0_f64);
        let mut accepted = None;
        for _ in 0..40 {
            let xt: Vec<f64> = x.iter().zip(&dir).map(|(a, b)| a + t * b).collect();
            let ft = if inside(&xt) {
                obj(&xt, &mut gn, s, evals)
            } else {
                f64::INFINITY
            };
            if ft > f + c1 * t * slope {
                hi = t;
            } else if dot(&gn, &dir) < c2 * slope {
                lo = t;
                accepted = Some((xt, ft, gn.clone())); // Armijo holds: kept if the search ends
            } else {
                accepted = Some((xt, ft, gn.clone()));
                break;
            }
            t = if hi.is_finite() {
                0.5 * (lo + hi)
            } else {
                2.0 * lo.max(t)
            };
            if hi.is_finite() && hi - lo < 1e-14 * (1.0 + lo) {
                break;
            }
        }
        let Some((xn, fnew, gnew)) = accepted else {
            return (x, it, false); // no decrease along d: a kink, as converged as BFGS gets
        };
        let sv: Vec<f64> = xn.iter().zip(&x).map(|(a, b)| a - b).collect();
        let yv: Vec<f64> = gnew.iter().zip(&g).map(|(a, b)| a - b).collect();
        let sy = dot(&sv, &yv);
        if sy > 1e-300 {
            if it == 0 {
                // scale the first inverse Hessian (Nocedal & Wright Eq. (6.20))
                let yy = dot(&yv, &yv);
                if yy > 0.0 {
                    h.iter_mut().for_each(|v| *v *= sy / yy);
                }
            }
            let hy: Vec<f64> = (0..n).map(|i| dot(&h[i * n..(i + 1) * n], &yv)).collect();
            let yhy = dot(&yv, &hy);
            let rho = 1.0 / sy;
            for i in 0..n {
                for j in 0..n {
                    h[i * n + j] += -rho * (hy[i] * sv[j] + sv[i] * hy[j])
                        + (rho * rho * yhy + rho) * sv[i] * sv[j];
                }
            }
        }
        let decrease = f - fnew;
        x = xn;
        g = gnew;
        f = fnew;
        if decrease <= st.tolerance.bound(f) {
            stalls += 1;
            if stalls >= 3 {
                return (x, it + 1, false);
            }
        } else {
            stalls = 0;
        }
    }
    (x, st.max_iterations, true)
}

/// inf over D = diag(1, e^x) of max_i σ̄(D M_i D⁻¹) for one family, from `start`.
fn minimize(fam: &dyn Family, start: Option<&[f64]>, st: &NonsquareSettings) -> ScaledBound {
    let n = fam.dim();
    let mut s = Scratch::default();
    let mut evals = 0;
    let zero = vec![0.0; n.saturating_sub(1)];
    let v0 = all_values(fam, &zero, &mut s, &mut evals);
    let (i0, unscaled) = argmax(&v0);
    if unscaled == 0.0 || n <= 1 {
        return ScaledBound {
            value: unscaled,
            d: vec![1.0; n],
            unscaled,
            argmax: i0,
            iterations: 0,
            evaluations: evals,
            status: if unscaled == 0.0 {
                ScalingStatus::Zero
            } else {
                ScalingStatus::Converged
            },
        };
    }
    let (mut bx, mut bf, mut bvals) = (zero.clone(), unscaled, v0);
    if let Some(x) = start {
        if x.len() == zero.len()
            && x.iter()
                .all(|v| v.is_finite() && v.abs() <= st.max_log_scaling)
        {
            let v = all_values(fam, x, &mut s, &mut evals);
            let (_, f) = argmax(&v);
            if f < bf {
                (bx, bf, bvals) = (x.to_vec(), f, v);
            }
        }
    }
    let mut set: Vec<usize> = (0..bvals.len())
        .filter(|&i| bvals[i] >= st.working_fraction * bf)
        .collect();
    let mut iterations = 0;
    let mut limited = true;
    for _ in 0..st.max_rounds {
        // BFGS, then compass steps of 8, 2, 0.5 and 0.125 in log d, then BFGS again from
        // where they led, while that still lowers the max (at most 1 + `restarts` times).
        // Where the infimum needs some d → 0 or ∞ (an output the loop hardly sees) f is
        // nearly flat along that log d and BFGS stops long before the box; the large
        // compass steps find that decrease, BFGS then polishes (and restarts with a fresh
        // inverse Hessian, which also helps at kinks).
        let mut g = vec![0.0; bx.len()];
        let mut x = bx.clone();
        let mut fx = max_over(fam, &set, &x, &mut g, &mut s, &mut evals);
        let mut it = 0;
        let mut hit_limit = false;
        for _ in 0..=st.restarts {
            let (y, more, lim) = bfgs(fam, &set, &x, st, &mut s, &mut evals);
            it += more;
            hit_limit |= lim;
            let mut fy = max_over(fam, &set, &y, &mut g, &mut s, &mut evals);
            let mut y = y;
            let mut step = 8.0;
            while step >= 0.1 {
                let mut improved = false;
                for i in 0..y.len() {
                    for sgn in [-1.0, 1.0] {
                        let mut z = y.clone();
                        z[i] = (z[i] + sgn * step).clamp(-st.max_log_scaling, st.max_log_scaling);
                        let fz = max_over(fam, &set, &z, &mut g, &mut s, &mut evals);
                        if fz < fy - st.tolerance.bound(fy) {
                            (y, fy, improved) = (z, fz, true);
                        }
                    }
                }
                if !improved {
                    step *= 0.25;
                }
            }
            let gain = fx - fy;
            if fy < fx {
                (x, fx) = (y, fy);
            }
            if gain <= st.tolerance.bound(fx) {
                break;
            }
        }
        iterations += it;
        let vals = all_values(fam, &x, &mut s, &mut evals);
        let (_, f) = argmax(&vals);
        let working_max = set
            .iter()
            .map(|&i| vals[i])
            .fold(f64::NEG_INFINITY, f64::max);
        if f < bf {
            (bx, bf) = (x, f);
        }
        // samples outside the working set that the minimization ran into
        let joining: Vec<usize> = (0..vals.len())
            .filter(|i| !set.contains(i) && vals[*i] >= st.working_fraction * f)
            .collect();
        let violated = joining.iter().any(|&i| vals[i] > working_max);
        set.extend(joining);
        set.sort_unstable();
        if !violated {
            limited = hit_limit;
            break;
        }
    }
    // the certificate: every sample at the returned D
    let vals = all_values(fam, &bx, &mut s, &mut evals);
    let (arg, value) = argmax(&vals);
    ScaledBound {
        value,
        d: scalings(&bx),
        unscaled,
        argmax: arg,
        iterations,
        evaluations: evals,
        status: if limited {
            ScalingStatus::IterationLimit
        } else {
            ScalingStatus::Converged
        },
    }
}

fn check_square(m: &[CMat]) -> Result<usize, UncertaintyError> {
    let n = m.first().map_or(0, |x| x.nrows());
    for x in m {
        if x.nrows() != n || x.ncols() != n {
            return Err(UncertaintyError::ShapeMismatch {
                what: "M_i",
                rows: x.nrows(),
                cols: x.ncols(),
                expected_rows: n,
                expected_cols: n,
            });
        }
    }
    Ok(n)
}

/// inf over D = diag(1, d_1, …) of max_i σ̄(D M_i D⁻¹) for square matrices of one size
/// (the kernel of the input criterion, public for checks). `start` is log d_1.., optional.
pub fn scaled_sigma_inf(
    m: &[CMat],
    start: Option<&[f64]>,
    settings: &NonsquareSettings,
) -> Result<ScaledBound, UncertaintyError> {
    if m.is_empty() {
        return Err(UncertaintyError::ZeroSamples);
    }
    let n = check_square(m)?;
    let fam = Square {
        n,
        m: m.iter().map(flat_rows).collect(),
    };
    Ok(minimize(&fam, start, settings))
}

fn check_pair(q22: &CMat, delta_a: &[CMat]) -> Result<(usize, usize), UncertaintyError> {
    if delta_a.is_empty() {
        return Err(UncertaintyError::ZeroSamples);
    }
    let (m, p) = (q22.nrows(), q22.ncols());
    for x in delta_a {
        if x.nrows() != p || x.ncols() != m {
            return Err(UncertaintyError::ShapeMismatch {
                what: "Δa",
                rows: x.nrows(),
                cols: x.ncols(),
                expected_rows: p,
                expected_cols: m,
            });
        }
    }
    Ok((m, p))
}

fn products(q22: &CMat, delta_a: &[CMat]) -> Vec<Vec<c64>> {
    let (m, p) = (q22.nrows(), q22.ncols());
    delta_a
        .iter()
        .map(|x| {
            (0..m * m)
                .map(|k| (0..p).map(|l| q22[(k / m, l)] * x[(l, k % m)]).sum())
                .collect()
        })
        .collect()
}

/// The input criterion (3a) at one frequency: inf over D_in of max_i σ̄(D_in Q22 Δa_i D_in⁻¹).
pub fn input_criterion(
    q22: &CMat,
    delta_a: &[CMat],
    start: Option<&[f64]>,
    settings: &NonsquareSettings,
) -> Result<ScaledBound, UncertaintyError> {
    let (m, _) = check_pair(q22, delta_a)?;
    let fam = Square {
        n: m,
        m: products(q22, delta_a),
    };
    Ok(minimize(&fam, start, settings))
}

/// The output criterion (3b) at one frequency: inf over D_out of max_i σ̄(D_out Δa_i Q22 D_out⁻¹).
pub fn output_criterion(
    q22: &CMat,
    delta_a: &[CMat],
    start: Option<&[f64]>,
    settings: &NonsquareSettings,
) -> Result<ScaledBound, UncertaintyError> {
    let (m, p) = check_pair(q22, delta_a)?;
    if p < m {
        // Δa Q22 is then the small one: treat it as square
        let prods: Vec<CMat> = delta_a
            .iter()
            .map(|x| super::small::matmul(x, q22))
            .collect();
        return scaled_sigma_inf(&prods, start, settings);
    }
    let fam = Factored {
        p,
        m,
        x: delta_a.iter().map(flat_rows).collect(),
        y: flat_rows(q22),
    };
    Ok(minimize(&fam, start, settings))
}

/// Both criteria at one grid frequency.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct NonsquarePoint {
    pub omega_rad_s: f64,
    /// (3a), D_in of size m
    pub input: ScaledBound,
    /// (3b), D_out of size p
    pub output: ScaledBound,
    /// max_i ρ(Q22 Δa_i) = max_i ρ(Δa_i Q22): a lower bound of both criteria (ρ is
    /// invariant under the scaling, and ρ ≤ σ̄)
    pub spectral_radius: f64,
}

/// One criterion over the grid.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CriterionSummary {
    pub peak: f64,
    pub peak_omega_rad_s: f64,
    /// value < 1 at every grid frequency
    pub certifies: bool,
    /// grid frequencies where value ≥ 1
    pub failing_frequencies: usize,
}

/// Which criterion, if either, certifies stability of the sampled set.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Verdict {
    Both,
    InputOnly,
    OutputOnly,
    Neither,
}

/// What a certificate from the sampled set means, for every report of these criteria.
pub const SAMPLED_SET_CAVEAT: &str = "the criteria take the sup over the sampled set Δa* = {G^i − Ḡ}, not over the parameter box: a certificate holds for the plants the samples stand for, only as far as Δa* is an adequate description of the uncertainty, on the grid frequencies only, and given a stable nominal loop and G^i with the unstable poles of Ḡ";

/// Both criteria on a grid.
#[derive(Debug, Clone, Serialize)]
pub struct NonsquareCriteria {
    pub omega_rad_s: Vec<f64>,
    pub samples: usize,
    pub points: Vec<NonsquarePoint>,
    pub input: CriterionSummary,
    pub output: CriterionSummary,
    pub verdict: Verdict,
    pub settings: NonsquareSettings,
    pub caveat: &'static str,
}

fn summary(points: &[NonsquarePoint], pick: impl Fn(&NonsquarePoint) -> f64) -> CriterionSummary {
    let mut k = 0;
    for (i, p) in points.iter().enumerate() {
        if pick(p) > pick(&points[k]) {
            k = i;
        }
    }
    let failing = points
        .iter()
        .filter(|p| pick(p) >= 1.0 || pick(p).is_nan())
        .count();
    CriterionSummary {
        peak: pick(&points[k]),
        peak_omega_rad_s: points[k].omega_rad_s,
        certifies: failing == 0,
        failing_frequencies: failing,
    }
}

/// Both criteria per frequency from Q22(jω_k) (m×p) and the sampled Δa_i(jω_k) (p×m),
/// `delta_a[k][i]` for frequency k and sample i. Chunks of `settings.chunk` frequencies
/// run in parallel, each warm-started frequency to frequency from D = I.
pub fn nonsquare_criteria(
    omega_rad_s: &[f64],
    q22: &[CMat],
    delta_a: &[Vec<CMat>],
    settings: &NonsquareSettings,
) -> Result<NonsquareCriteria, UncertaintyError> {
    if omega_rad_s.is_empty() {
        return Err(UncertaintyError::EmptyGrid);
    }
    for len in [q22.len(), delta_a.len()] {
        if len != omega_rad_s.len() {
            return Err(UncertaintyError::GridMismatch {
                given: len,
                expected: omega_rad_s.len(),
            });
        }
    }
    let samples = delta_a[0].len();
    if samples == 0 {
        return Err(UncertaintyError::ZeroSamples);
    }
    for (q, da) in q22.iter().zip(delta_a) {
        check_pair(q, da)?;
        if da.len() != samples {
            return Err(UncertaintyError::ShapeMismatch {
                what: "the sampled set (samples per frequency)",
                rows: da.len(),
                cols: 1,
                expected_rows: samples,
                expected_cols: 1,
            });
        }
    }
    let chunk = settings.chunk.max(1);
    let idx: Vec<usize> = (0..omega_rad_s.len()).collect();
    let points: Vec<NonsquarePoint> = idx
        .par_chunks(chunk)
        .map(|ks| {
            let mut start_in: Option<Vec<f64>> = None;
            let mut start_out: Option<Vec<f64>> = None;
            let mut out = Vec::with_capacity(ks.len());
            for &k in ks {
                let input = input_criterion(&q22[k], &delta_a[k], start_in.as_deref(), settings)?;
                let output =
                    output_criterion(&q22[k], &delta_a[k], start_out.as_deref(), settings)?;
                let log = |d: &[f64]| d[1..].iter().map(|v| v.ln()).collect::<Vec<_>>();
                start_in = Some(log(&input.d));
                start_out = Some(log(&output.d));
                let mut rho = 0.0_f64;
                for m in products(&q22[k], &delta_a[k]) {
                    let n = q22[k].nrows();
                    let mm = CMat::from_fn(n, n, |r, c| m[r * n + c]);
                    rho =
                        rho.max(spectral_radius(mm.as_ref()).map_err(|e| {
                            UncertaintyError::Model(crate::model::ModelError::from(e))
                        })?);
                }
                out.push(NonsquarePoint {
                    omega_rad_s: omega_rad_s[k],
                    input,
                    output,
                    spectral_radius: rho,
                });
            }
            Ok(out)
        })
        .collect::<Result<Vec<Vec<_>>, UncertaintyError>>()?
        .into_iter()
        .flatten()
        .collect();
    let input = summary(&points, |p| p.input.value);
    let output = summary(&points, |p| p.output.value);
    let verdict = match (input.certifies, output.certifies) {
        (true, true) => Verdict::Both,
        (true, false) => Verdict::InputOnly,
        (false, true) => Verdict::OutputOnly,
        (false, false) => Verdict::Neither,
    };
    Ok(NonsquareCriteria {
        omega_rad_s: omega_rad_s.to_vec(),
        samples,
        points,
        input,
        output,
        verdict,
        settings: settings.clone(),
        caveat: SAMPLED_SET_CAVEAT,
    })
}

/// Δa_i(jω_k) = G(δ_i)(jω_k) − Ḡ(jω_k) in `scaling`'s signals, as `[k][i]`.
pub fn sampled_delta_a(
    plant: &ParametricPlant,
    scaling: &SignalScaling,
    deltas: &[Vec<f64>],
    omega_rad_s: &[f64],
) -> Result<Vec<Vec<CMat>>, UncertaintyError> {
    let nominal = FrequencyResponder::new(&scaling.apply(plant.nominal())?)?;
    let g_nom: Vec<CMat> = omega_rad_s
        .iter()
        .map(|&w| nominal.eval(w))
        .collect::<Result<_, _>>()?;
    let per_sample: Vec<Vec<CMat>> = deltas
        .par_iter()
        .map(|d| {
            let r = FrequencyResponder::new(&plant_at(plant, scaling, d)?)?;
            let (mut work, mut gi) = (ResolventWork::default(), CMat::new());
            omega_rad_s
                .iter()
                .zip(&g_nom)
                .map(|(&w, g)| {
                    r.eval_into(w, &mut work, &mut gi)?;
                    Ok(sub(&gi, g))
                })
                .collect::<Result<Vec<_>, UncertaintyError>>()
        })
        .collect::<Result<_, _>>()?;
    Ok((0..omega_rad_s.len())
        .map(|k| per_sample.iter().map(|s| s[k].clone()).collect())
        .collect())
}

/// The criteria's assumptions, checked on the inputs of [`nonsquare_criteria_sampled`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct NonsquareAssumptions {
    /// the nominal loop with u = −(K1 + K2) y is stable
    pub nominal_closed_loop_stable: bool,
    pub nominal_unstable_poles: usize,
    /// samples whose G^i has a different number of unstable poles than Ḡ
    pub samples_with_other_unstable_pole_count: usize,
}

/// [`nonsquare_criteria`] for a constant controller (physical units, as in the problem
/// file) and sampled parameter values, in `scaling`'s signals: Q22 from the scaled
/// nominal plant and K_s = S_in⁻¹ K S_out, Δa from [`sampled_delta_a`].
pub fn nonsquare_criteria_sampled(
    plant: &ParametricPlant,
    scaling: &SignalScaling,
    controller: &Controller,
    deltas: &[Vec<f64>],
    omega_rad_s: &[f64],
    settings: &NonsquareSettings,
) -> Result<(NonsquareCriteria, NonsquareAssumptions), UncertaintyError> {
    if deltas.is_empty() {
        return Err(UncertaintyError::ZeroSamples);
    }
    let cl = closed_loop_poles(plant.nominal(), &controller.feedback())?;
    let nominal_unstable_poles = plant.nominal().unstable_pole_count()?;
    let other = deltas
        .par_iter()
        .map(|d| Ok(plant.at(d)?.unstable_pole_count()? != nominal_unstable_poles))
        .collect::<Result<Vec<bool>, UncertaintyError>>()?
        .into_iter()
        .filter(|&b| b)
        .count();
    let ks = controller.scaled(&scaling.input, &scaling.output);
    let nominal = FrequencyResponder::new(&scaling.apply(plant.nominal())?)?;
    let g: Vec<CMat> = omega_rad_s
        .iter()
        .map(|&w| nominal.eval(w))
        .collect::<Result<_, _>>()?;
    let k = ControllerResponse::constant(&ks.K1, &ks.K2, omega_rad_s);
    let q22 = q22_unstructured(&g, omega_rad_s, &k)?;
    let da = sampled_delta_a(plant, scaling, deltas, omega_rad_s)?;
    let criteria = nonsquare_criteria(omega_rad_s, &q22, &da, settings)?;
    Ok((
        criteria,
        NonsquareAssumptions {
            nominal_closed_loop_stable: cl.stable,
            nominal_unstable_poles,
            samples_with_other_unstable_pole_count: other,
        },
    ))
}
