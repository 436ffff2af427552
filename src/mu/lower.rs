//! Lower bound: μ(Q) ≥ 1/σ̄(Δ) for any structured Δ with det(I − QΔ) = 0 (seed Eq. (2b)),
//! returned together with that Δ.
//!
//! * Complex structures (complex scalars and full blocks): Packard–Doyle power iteration.
//!   For a structured "unitary" U (|u_i| = 1 on scalars, rank-one σ̄ = 1 on full blocks)
//!   every eigenvalue λ of QU gives Δ = U/λ with σ̄(Δ) = 1/|λ| and det(I − QΔ) = 0, so
//!   μ ≥ ρ(QU). The iteration alternates a ← Q U a/‖·‖ (right eigenvector of QU),
//!   w ← Qᴴ Uᴴ w… (left) and the alignment of U with (a, w) that maximises the first-order
//!   growth of λ: u_i = conj(w_iᴴ a_i)/|w_iᴴ a_i|, U_i = w_i a_iᴴ/(‖w_i‖‖a_i‖). Each run is
//!   certified by the eigenvalues of QU.
//! * Structures with real blocks (ours, instead of Young–Doyle's mixed power iteration):
//!   for a direction Δ₀ (real δ_i ∈ [−1, 1], complex blocks of norm 1 with a free phase θ_i)
//!   a *real* eigenvalue λ of QΔ₀ gives Δ = Δ₀/λ. We keep an eigenvalue on the real axis
//!   by minimum-norm Newton steps on Im λ = 0 ("restoration", dλ = yᴴQ dΔ₀ x / yᴴx) and
//!   climb Re λ along its gradient projected on the tangent of that constraint and on the
//!   box, with an adaptive step that is accepted only if the restored, certified λ grew.
//!   Seeds: the caller's previous Δ, the power iteration with real blocks treated as complex
//!   (phases projected to the real line), and seeded random directions.
//!
//! Every candidate is verified on Q itself: an eigenvalue of QΔ within `check_tol` of 1.
//! If nothing is found the bound is 0 with no Δ (never NaN).

use faer::{c64, MatRef};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::linalg::{CMat, Tolerance};

use super::structure::{Block, BlockStructure, DeltaPart};
use super::{MuError, MuSettings, SolveStatus, WarmStart};
use crate::linalg::kernels::{self, matvec, matvec_adj, norm};

/// Settings of the lower bound.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LowerSettings {
    /// Seed of the random restarts (default 0); results are a function of it.
    pub seed: u64,
    /// Random restarts in addition to the deterministic seeds (default 1), tried only while
    /// the lower bound is more than `restart_gap` (relative) below the upper bound.
    pub restarts: usize,
    /// See `restarts` (default 0.02).
    pub restart_gap: f64,
    /// Further random directions tried, all of them, on structures with real blocks when
    /// no planned start has given a verified Δ (default 4): real μ is discontinuous, and
    /// where the planned starts find nothing these narrow the gap to the upper bound at
    /// no measurable cost (docs/performance.md).
    pub restarts_if_none: usize,
    /// Power iterations per start (default 100).
    pub power_max_iter: usize,
    /// Power iteration stops when the growth estimate changes by less than this, relative
    /// (default 1e-10).
    pub power_tol: f64,
    /// Projected-gradient ascent steps per start for real blocks (default 30).
    pub ascent_max_iter: usize,
    /// Newton steps per restoration of Im λ = 0 (default 8).
    pub restore_max_iter: usize,
    /// |Im λ| ≤ real_tol·|λ| counts as real, after which Δ = Δ₀/Re λ (default 1e-13).
    pub real_tol: f64,
    /// Ascent stops when its trust radius (‖step‖∞ on the δ's and phases) is below this
    /// (default 1e-5).
    pub min_step: f64,
    /// Step halvings tried per ascent iteration before giving up (default 5).
    pub max_halvings: usize,
    /// Ascent stops when an accepted step raised λ by less than this, relative
    /// (default 1e-9).
    pub ascent_tol: f64,
    /// All searches stop once the lower bound is within this relative gap of the upper
    /// bound passed in (default 1e-7): nothing better can be found.
    pub gap_tol: f64,
    /// A Δ is accepted only if some eigenvalue of QΔ is within `check_tol.bound(1)` of 1
    /// (default abs 1e-8, rel 0).
    pub check_tol: Tolerance,
}

impl Default for LowerSettings {
    fn default() -> Self {
        Self {
            seed: 0,
            restarts: 1,
            restart_gap: 0.02,
            restarts_if_none: 4,
            power_max_iter: 100,
            power_tol: 1e-10,
            ascent_max_iter: 30,
            restore_max_iter: 8,
            real_tol: 1e-13,
            min_step: 1e-5,
            max_halvings: 5,
            ascent_tol: 1e-9,
            gap_tol: 1e-7,
            check_tol: Tolerance::new(1e-8, 0.0),
        }
    }
}

impl LowerSettings {
    pub fn validate(&self) -> Result<(), MuError> {
        let bad = |field: &'static str, reason: &str| MuError::Settings {
            field,
            reason: reason.to_string(),
        };
        if self.power_max_iter == 0 {
            return Err(bad("lower.power_max_iter", "must be at least 1"));
        }
        if !(self.power_tol.is_finite() && self.power_tol > 0.0) {
            return Err(bad("lower.power_tol", "must be finite and > 0"));
        }
        if !(self.real_tol.is_finite() && self.real_tol > 0.0 && self.real_tol < 1e-3) {
            return Err(bad("lower.real_tol", "must lie in (0, 1e-3)"));
        }
        if !(self.min_step.is_finite() && self.min_step > 0.0) {
            return Err(bad("lower.min_step", "must be finite and > 0"));
        }
        if !(self.ascent_tol.is_finite() && self.ascent_tol >= 0.0) {
            return Err(bad("lower.ascent_tol", "must be finite and ≥ 0"));
        }
        if !(self.restart_gap.is_finite() && self.restart_gap >= 0.0) {
            return Err(bad("lower.restart_gap", "must be finite and ≥ 0"));
        }
        if !(self.gap_tol.is_finite() && self.gap_tol >= 0.0) {
            return Err(bad("lower.gap_tol", "must be finite and ≥ 0"));
        }
        if !self.check_tol.is_nonnegative() {
            return Err(bad("lower.check_tol", "abs and rel must be ≥ 0"));
        }
        Ok(())
    }
}

/// A lower bound with the perturbation that proves it.
#[derive(Debug, Clone)]
pub struct LowerBound {
    /// 1/σ̄(Δ), or 0 when no destabilising Δ was found.
    pub bound: f64,
    /// Δ with the structure, σ̄(Δ) = 1/bound, det(I − QΔ) = 0 to round-off.
    pub perturbation: Option<CMat>,
    /// Eigen-decompositions and power iterations spent (a cost measure).
    pub iterations: usize,
    pub status: SolveStatus,
}

/// A search direction: per block, a real δ ∈ [−1, 1], a unit complex scalar, or a full
/// block of norm 1; `theta` rotates the complex blocks.
#[derive(Clone, Debug)]
struct Dir {
    parts: Vec<DeltaPart>,
}

impl Dir {
    fn matrix(&self, s: &BlockStructure) -> CMat {
        s.assemble(&self.parts)
            .expect("directions are built to fit")
    }

    /// M Δ₀ for M shaped like Q. Scalar blocks make Δ₀ diagonal, so their columns of the
    /// product are M's columns scaled: O(n²) against the O(n³) of the dense product, which
    /// only a full block needs (1–3 % of the 23×23 real-block sweep's time, measured).
    fn applied_to(&self, m: MatRef<'_, c64>, s: &BlockStructure) -> CMat {
        let scalars: Option<Vec<c64>> = self
            .parts
            .iter()
            .map(|p| match p {
                DeltaPart::Real(x) => Some(c64::new(*x, 0.0)),
                DeltaPart::Complex(z) => Some(*z),
                DeltaPart::Full(_) => None,
            })
            .collect();
        let Some(scalars) = scalars else {
            return m * &self.matrix(s);
        };
        let mut a = CMat::zeros(m.nrows(), s.delta_shape().1);
        for (i, d) in scalars.into_iter().enumerate() {
            // Δ₀[c, b] = d for the pairs (b, c) of block i's rows and columns of Q
            for (b, c) in s.q_rows(i).zip(s.q_cols(i)) {
                for r in 0..m.nrows() {
                    a[(r, b)] = m[(r, c)] * d;
                }
            }
        }
        a
    }
}

/// The unit-norm structured U aligned with (a, w) (see the module doc).
fn align(s: &BlockStructure, a: &[c64], w: &[c64], real_as_complex: bool) -> Vec<DeltaPart> {
    s.blocks()
        .iter()
        .enumerate()
        .map(|(i, b)| {
            let (rr, cc) = (s.q_rows(i), s.q_cols(i));
            match b {
                Block::RealScalar { .. } | Block::ComplexScalar { .. } => {
                    let c: c64 = rr
                        .clone()
                        .zip(cc.clone())
                        .map(|(r, k)| w[k].conj() * a[r])
                        .sum();
                    let u = if c.norm() > 0.0 {
                        c.conj() / c.norm()
                    } else {
                        c64::new(1.0, 0.0)
                    };
                    if b.is_real() && !real_as_complex {
                        DeltaPart::Real(if u.re >= 0.0 { 1.0 } else { -1.0 })
                    } else {
                        DeltaPart::Complex(u)
                    }
                }
                Block::FullComplex { rows, cols } => {
                    let (na, nw) = (norm(&a[rr.clone()]), norm(&w[cc.clone()]));
                    let m = if na > 0.0 && nw > 0.0 {
                        CMat::from_fn(*rows, *cols, |p, q| {
                            w[cc.start + p] * a[rr.start + q].conj() / (na * nw)
                        })
                    } else {
                        CMat::from_fn(*rows, *cols, |p, q| {
                            c64::new(if p == 0 && q == 0 { 1.0 } else { 0.0 }, 0.0)
                        })
                    };
                    DeltaPart::Full(m)
                }
            }
        })
        .collect()
}

/// Packard–Doyle power iteration from (a, w); returns the aligned U and iterations used.
fn power_iteration(
    m: MatRef<'_, c64>,
    s: &BlockStructure,
    mut a: Vec<c64>,
    mut w: Vec<c64>,
    st: &LowerSettings,
) -> (Vec<DeltaPart>, usize) {
    let na = norm(&a);
    let nw = norm(&w);
    if na == 0.0 || nw == 0.0 {
        return (align(s, &a, &w, true), 0);
    }
    a.iter_mut().for_each(|z| *z /= na);
    w.iter_mut().for_each(|z| *z /= nw);
    let mut beta_prev = f64::NAN;
    let mut it = 0;
    while it < st.power_max_iter {
        it += 1;
        let u = align(s, &a, &w, true);
        let um = s.assemble_complexified(&u).expect("aligned parts fit");
        let b = matvec(um.as_ref(), &a);
        let z = matvec_adj(um.as_ref(), &w);
        let a2 = matvec(m, &b);
        let w2 = matvec_adj(m, &z);
        let beta = norm(&a2);
        let nw2 = norm(&w2);
        if beta == 0.0 || nw2 == 0.0 {
            break;
        }
        a = a2.into_iter().map(|x| x / beta).collect();
        w = w2.into_iter().map(|x| x / nw2).collect();
        if (beta - beta_prev).abs() <= st.power_tol * beta {
            break;
        }
        beta_prev = beta;
    }
    (align(s, &a, &w, true), it)
}

/// The candidate Δ = U/λ for the largest |λ| of MU (all-complex structures).
fn certify_complex(
    m: MatRef<'_, c64>,
    s: &BlockStructure,
    parts: &[DeltaPart],
) -> Result<Option<(f64, CMat)>, MuError> {
    let u = s.assemble(parts)?;
    let mu = m * &u;
    let vals = kernels::eigvals(mu.as_ref())?;
    let Some(lam) = vals
        .into_iter()
        .max_by(|x, y| x.norm().total_cmp(&y.norm()))
    else {
        return Ok(None);
    };
    if !(lam.norm() > 0.0 && lam.norm().is_finite()) {
        return Ok(None);
    }
    let inv = c64::new(1.0, 0.0) / lam;
    Ok(Some((lam.norm(), &u * faer::Scale(inv))))
}

/// Verify det(I − QΔ) ≈ 0 on the original Q and report 1/σ̄(Δ).
fn verify(q: MatRef<'_, c64>, delta: &CMat, tol: &Tolerance) -> Result<Option<f64>, MuError> {
    let qd = q * delta;
    let vals = kernels::eigvals(qd.as_ref())?;
    let dist = vals
        .iter()
        .map(|l| (c64::new(1.0, 0.0) - l).norm())
        .fold(f64::INFINITY, f64::min);
    if dist > tol.bound(1.0) {
        return Ok(None);
    }
    let sig = kernels::sigma_max(delta.as_ref())?;
    if sig > 0.0 && sig.is_finite() {
        Ok(Some(1.0 / sig))
    } else {
        Ok(None)
    }
}

fn random_unit(rng: &mut ChaCha8Rng, n: usize) -> Vec<c64> {
    let v: Vec<c64> = (0..n)
        .map(|_| c64::new(rng.gen::<f64>() - 0.5, rng.gen::<f64>() - 0.5))
        .collect();
    let nv = norm(&v);
    v.into_iter().map(|z| z / nv).collect()
}

fn random_dir(rng: &mut ChaCha8Rng, s: &BlockStructure) -> Dir {
    let mut parts: Vec<DeltaPart> = s
        .blocks()
        .iter()
        .map(|b| match b {
            Block::RealScalar { .. } => DeltaPart::Real(2.0 * rng.gen::<f64>() - 1.0),
            Block::ComplexScalar { .. } => DeltaPart::Complex(c64::from_polar(
                1.0,
                std::f64::consts::TAU * rng.gen::<f64>(),
            )),
            Block::FullComplex { rows, cols } => {
                let x = random_unit(rng, *rows);
                let y = random_unit(rng, *cols);
                DeltaPart::Full(CMat::from_fn(*rows, *cols, |p, q| x[p] * y[q].conj()))
            }
        })
        .collect();
    normalize_real(&mut parts, s);
    Dir { parts }
}

/// In an all-real structure rescale so max |δ_i| = 1 (λ scales with it); with complex
/// blocks present the complex norms are 1 already and real δ's are clamped to [−1, 1].
fn normalize_real(parts: &mut [DeltaPart], s: &BlockStructure) {
    if s.all_real() {
        let mx = parts
            .iter()
            .map(|p| match p {
                DeltaPart::Real(x) => x.abs(),
                _ => 0.0,
            })
            .fold(0.0, f64::max);
        if mx > 0.0 {
            for p in parts.iter_mut() {
                if let DeltaPart::Real(x) = p {
                    *x /= mx;
                }
            }
        }
    } else {
        for p in parts.iter_mut() {
            if let DeltaPart::Real(x) = p {
                *x = x.clamp(-1.0, 1.0);
            }
        }
    }
}

/// A direction from a (complex-ified) U and the eigenvalue it produced: rotate so λ is real
/// positive, then project the real blocks onto the real line.
fn dir_from_complex(parts: &[DeltaPart], s: &BlockStructure, phase: c64) -> Dir {
    let mut out: Vec<DeltaPart> = parts
        .iter()
        .zip(s.blocks())
        .map(|(p, b)| match (p, b) {
            (DeltaPart::Complex(z), Block::RealScalar { .. }) => DeltaPart::Real((z * phase).re),
            (DeltaPart::Complex(z), _) => DeltaPart::Complex(z * phase),
            (DeltaPart::Full(m), _) => DeltaPart::Full(m * faer::Scale(phase)),
            (DeltaPart::Real(x), _) => DeltaPart::Real(*x),
        })
        .collect();
    normalize_real(&mut out, s);
    Dir { parts: out }
}

/// A direction from a previous Δ (any scale): its blocks, normalised.
fn dir_from_delta(delta: &CMat, s: &BlockStructure) -> Result<Dir, MuError> {
    if s.structure_defect(delta.as_ref()).is_infinite() {
        return Err(MuError::WarmStart {
            reason: "the warm perturbation has the wrong shape".into(),
        });
    }
    let sig = kernels::sigma_max(delta.as_ref())?;
    let sc = if sig > 0.0 { 1.0 / sig } else { 1.0 };
    let mut parts: Vec<DeltaPart> = s
        .blocks()
        .iter()
        .enumerate()
        .map(|(i, b)| {
            let (r0, c0) = (s.q_cols(i).start, s.q_rows(i).start);
            match b {
                Block::RealScalar { .. } => DeltaPart::Real(delta[(r0, c0)].re * sc),
                Block::ComplexScalar { .. } => {
                    let z = delta[(r0, c0)];
                    DeltaPart::Complex(if z.norm() > 0.0 {
                        z / z.norm()
                    } else {
                        c64::new(1.0, 0.0)
                    })
                }
                Block::FullComplex { rows, cols } => {
                    let m = CMat::from_fn(*rows, *cols, |p, q| delta[(r0 + p, c0 + q)]);
                    let nm = kernels::sigma_max(m.as_ref()).unwrap_or(0.0);
                    if nm > 0.0 {
                        DeltaPart::Full(&m * faer::Scale(c64::new(1.0 / nm, 0.0)))
                    } else {
                        DeltaPart::Full(CMat::from_fn(*rows, *cols, |p, q| {
                            c64::new(if p == 0 && q == 0 { 1.0 } else { 0.0 }, 0.0)
                        }))
                    }
                }
            }
        })
        .collect();
    normalize_real(&mut parts, s);
    Ok(Dir { parts })
}

/// The tracked eigenvalue of MΔ₀ with its derivatives with respect to the parameters
/// (δ_i for real blocks, the phase θ_i for complex ones), and its right and left
/// eigenvectors x, y.
struct Tracked {
    lambda: c64,
    grad: Vec<c64>,
    x: Vec<c64>,
    y: Vec<c64>,
}

/// Inverse-iteration steps tried before [`track`] falls back to the full
/// eigen-decomposition. On 64-point stretches of the random 23×23 `[11,1,1,5,5]` sweep
/// (points 600 and 900) 3 steps left 808 and 543 tracks to the Schur form, 4 steps 174 and
/// 156, 6 steps 13 and 20, while the LUs per stretch stayed at 28–32 thousand and the mean
/// gap (upper − lower)/upper went from 0.305 and 0.255 to 0.299 and 0.251.
const INVERSE_STEPS: usize = 6;

/// The eigentriple (λ, x, y) of `a` near σ by inverse iteration from the right and left
/// vectors x₀, y₀ of a nearby matrix, λ = yᴴ a x / yᴴ x, the first step shifted by σ and
/// the next ones by the last λ (two-sided Rayleigh quotient iteration: with the shift fixed
/// at a predicted σ, a third of the tracks of a 23×23 sweep's restorations did not converge
/// in three steps, and fell back to a Schur form; with the Rayleigh shifts 4 % did in three
/// steps, 0.1 % do in six); None unless both residuals
/// ‖a x − λ x‖, ‖aᴴ y − λ̄ y‖ fell to 16 ε ‖a‖_F within [`INVERSE_STEPS`] steps.
fn nearest_eigentriple(a: &CMat, sigma: c64, x0: &[c64], y0: &[c64]) -> Option<Eigentriple> {
    use faer::linalg::solvers::Solve;
    use faer::MatMut;
    let n = a.nrows();
    let lu_at = |sigma: c64| {
        let mut shifted = a.clone();
        for i in 0..n {
            shifted[(i, i)] -= sigma;
        }
        shifted.partial_piv_lu()
    };
    let mut lu = lu_at(sigma);
    let dot = |u: &[c64], v: &[c64]| -> c64 { u.iter().zip(v).map(|(p, q)| p.conj() * q).sum() };
    let unit = |v: &mut [c64]| {
        let nv = norm(v);
        (nv > 0.0 && nv.is_finite()).then(|| v.iter_mut().for_each(|z| *z *= 1.0 / nv))
    };
    // ‖a v − λ v‖ given a v
    let residual = |av: &[c64], v: &[c64], l: c64| {
        av.iter()
            .zip(v)
            .map(|(p, q)| (p - q * l).norm_sqr())
            .sum::<f64>()
            .sqrt()
    };
    let (mut x, mut y) = (x0.to_vec(), y0.to_vec());
    let tol = 16.0 * f64::EPSILON * a.norm_l2();
    for step in 1..=INVERSE_STEPS {
        lu.solve_in_place(MatMut::from_column_major_slice_mut(&mut x, n, 1));
        lu.solve_adjoint_in_place(MatMut::from_column_major_slice_mut(&mut y, n, 1));
        unit(&mut x)?;
        unit(&mut y)?;
        let (ax, ahy) = (matvec(a.as_ref(), &x), matvec_adj(a.as_ref(), &y));
        let yx = dot(&y, &x);
        if yx.norm() < f64::MIN_POSITIVE {
            return None;
        }
        let lambda = dot(&y, &ax) / yx;
        if residual(&ax, &x, lambda) <= tol && residual(&ahy, &y, lambda.conj()) <= tol {
            return Some((lambda, x, y));
        }
        // the next steps shift to the two-sided Rayleigh quotient (cubic convergence)
        if step < INVERSE_STEPS {
            lu = lu_at(lambda);
        }
    }
    None
}

/// An eigenvalue λ with its right and left eigenvectors x, y.
type Eigentriple = (c64, Vec<c64>, Vec<c64>);

/// Index of the eigenvalue nearest `target` (without one, the largest by |Re λ| − |Im λ|).
fn chosen_index(values: &[c64], target: Option<c64>) -> usize {
    let n = values.len();
    match target {
        Some(t) => (0..n)
            .min_by(|&i, &j| (values[i] - t).norm().total_cmp(&(values[j] - t).norm()))
            .unwrap_or(0),
        None => (0..n)
            .max_by(|&i, &j| {
                let sc = |z: c64| z.re.abs() - z.im.abs();
                sc(values[i]).total_cmp(&sc(values[j]))
            })
            .unwrap_or(0),
    }
}

/// The eigentriple of `a` chosen by [`chosen_index`], None if all eigenvalues are 0: the
/// eigenvalues alone (a Schur form without its vectors), then inverse iteration at the
/// chosen one from a fixed start, which converges in a step or two at an eigenvalue known
/// to round-off; the full eigen-decomposition only where that does not converge.
fn chosen_eigentriple(a: &CMat, target: Option<c64>) -> Result<Option<Eigentriple>, MuError> {
    let n = a.nrows();
    let values = kernels::eigvals(a.as_ref())?;
    if values.iter().all(|z| z.norm() == 0.0) {
        return Ok(None);
    }
    let lambda = values[chosen_index(&values, target)];
    // a start with no special structure, so that no eigenvector is orthogonal to it
    let start: Vec<c64> = (0..n)
        .map(|i| c64::from_polar(1.0, 1.0 + 0.7 * i as f64))
        .collect();
    if let Some(found) = nearest_eigentriple(a, lambda, &start, &start) {
        if (found.0 - lambda).norm() <= 1e-8 * lambda.norm() {
            return Ok(Some(found));
        }
    }
    let e = kernels::eig_lr(a.as_ref())?;
    let idx = chosen_index(&e.values, target);
    Ok(Some((
        e.values[idx],
        (0..n).map(|i| e.right[(i, idx)]).collect(),
        (0..n).map(|i| e.left[(i, idx)]).collect(),
    )))
}

/// The eigenvalue of MΔ₀ nearest `target` (without one, the largest by |Re λ| − |Im λ|):
/// by inverse iteration from `near`'s eigenvectors when both are given and it converges,
/// else by [`chosen_eigentriple`].
fn track(
    m: MatRef<'_, c64>,
    s: &BlockStructure,
    dir: &Dir,
    target: Option<c64>,
    near: Option<&Tracked>,
) -> Result<Option<Tracked>, MuError> {
    let a = dir.applied_to(m, s);
    let inverse = match (target, near) {
        (Some(t), Some(p)) => nearest_eigentriple(&a, t, &p.x, &p.y),
        _ => None,
    };
    let found = match inverse {
        Some(found) => Some(found),
        None => chosen_eigentriple(&a, target)?,
    };
    let Some((lambda, x, y)) = found else {
        return Ok(None);
    };
    let denom: c64 = y.iter().zip(&x).map(|(yi, xi)| yi.conj() * xi).sum();
    if denom.norm() < f64::MIN_POSITIVE {
        return Ok(None);
    }
    let w = matvec_adj(m, &y);
    let grad = s
        .blocks()
        .iter()
        .enumerate()
        .map(|(i, b)| {
            let (rr, cc) = (s.q_rows(i), s.q_cols(i));
            let j = c64::new(0.0, 1.0);
            match (b, &dir.parts[i]) {
                (Block::RealScalar { .. }, _) => {
                    rr.zip(cc).map(|(r, k)| w[k].conj() * x[r]).sum::<c64>() / denom
                }
                (Block::ComplexScalar { .. }, DeltaPart::Complex(u)) => {
                    j * u * rr.zip(cc).map(|(r, k)| w[k].conj() * x[r]).sum::<c64>() / denom
                }
                (Block::FullComplex { .. }, DeltaPart::Full(um)) => {
                    let ux = matvec(um.as_ref(), &x[rr]);
                    j * cc.zip(ux).map(|(k, v)| w[k].conj() * v).sum::<c64>() / denom
                }
                _ => c64::new(0.0, 0.0),
            }
        })
        .collect();
    Ok(Some(Tracked { lambda, grad, x, y }))
}

/// Move the direction by `step` (δ's added, phases rotated), then renormalise.
fn moved(dir: &Dir, s: &BlockStructure, step: &[f64]) -> Dir {
    let mut parts: Vec<DeltaPart> = dir
        .parts
        .iter()
        .zip(step)
        .map(|(p, &t)| match p {
            DeltaPart::Real(x) => DeltaPart::Real(x + t),
            DeltaPart::Complex(z) => DeltaPart::Complex(z * c64::from_polar(1.0, t)),
            DeltaPart::Full(m) => DeltaPart::Full(m * faer::Scale(c64::from_polar(1.0, t))),
        })
        .collect();
    normalize_real(&mut parts, s);
    Dir { parts }
}

fn flipped(dir: &Dir) -> Dir {
    Dir {
        parts: dir
            .parts
            .iter()
            .map(|p| match p {
                DeltaPart::Real(x) => DeltaPart::Real(-x),
                DeltaPart::Complex(z) => DeltaPart::Complex(-z),
                DeltaPart::Full(m) => DeltaPart::Full(m * faer::Scale(c64::new(-1.0, 0.0))),
            })
            .collect(),
    }
}

/// Which parameters may move: real δ's strictly inside the box, or on its boundary with the
/// gradient pointing inwards; phases always. (In an all-real structure the largest |δ| sits
/// on the box by normalisation, and λ grows along the radial direction, so it is pinned.)
fn free_mask(dir: &Dir, grad: &[f64]) -> Vec<bool> {
    dir.parts
        .iter()
        .zip(grad)
        .map(|(p, &g)| match p {
            DeltaPart::Real(x) => !((*x >= 1.0 && g > 0.0) || (*x <= -1.0 && g < 0.0)),
            _ => true,
        })
        .collect()
}

/// Newton on Im λ = 0 with minimum-norm steps; returns the direction with λ real positive
/// and the parameter change the Newton steps made.
fn restore(
    m: MatRef<'_, c64>,
    s: &BlockStructure,
    mut dir: Dir,
    mut target: Option<c64>,
    near: Option<&Tracked>,
    st: &LowerSettings,
    evals: &mut usize,
) -> Result<Option<(Dir, Tracked, Vec<f64>)>, MuError> {
    let mut prev_rel = f64::INFINITY;
    let mut slow = 0;
    let mut total = vec![0.0; s.len()];
    // the eigenvectors of the last matrix: each Newton step changes it a little
    let mut last: Option<Tracked> = None;
    for _ in 0..=st.restore_max_iter {
        *evals += 1;
        let Some(t) = track(m, s, &dir, target, last.as_ref().or(near))? else {
            return Ok(None);
        };
        if t.lambda.re < 0.0 {
            // −Δ₀ has eigenvalue −λ; its derivatives differ in sign per kind, so re-track
            dir = flipped(&dir);
            target = Some(-t.lambda);
            total.iter_mut().for_each(|v| *v = 0.0);
            // −MΔ₀ has the same eigenvectors
            last = Some(t);
            continue;
        }
        let rel = t.lambda.im.abs() / t.lambda.norm();
        if rel <= st.real_tol {
            return Ok(Some((dir, t, total)));
        }
        // Newton converges quadratically near a real crossing; a residual that does not
        // halve twice means there is none nearby
        if rel > 0.5 * prev_rel {
            slow += 1;
            if slow >= 2 {
                return Ok(None);
            }
        }
        prev_rel = rel;
        let gi: Vec<f64> = t.grad.iter().map(|g| g.im).collect();
        let push: Vec<f64> = gi.iter().map(|g| -g * t.lambda.im.signum()).collect();
        let free = free_mask(&dir, &push);
        let nn: f64 = gi
            .iter()
            .zip(&free)
            .filter(|(_, f)| **f)
            .map(|(g, _)| g * g)
            .sum();
        if nn <= 0.0 {
            return Ok(None);
        }
        let c = -t.lambda.im / nn;
        let step: Vec<f64> = gi
            .iter()
            .zip(&free)
            .map(|(g, f)| if *f { c * g } else { 0.0 })
            .collect();
        let pred: c64 = t.lambda + t.grad.iter().zip(&step).map(|(g, dx)| g * *dx).sum::<c64>();
        dir = moved(&dir, s, &step);
        total.iter_mut().zip(&step).for_each(|(a, b)| *a += b);
        target = Some(pred);
        last = Some(t);
    }
    Ok(None)
}

/// Ascent of a real eigenvalue from `dir`: maximise Re λ on {Im λ = 0} ∩ box by a reduced
/// quasi-Newton method. With the least-squares multiplier ν = ⟨∇Re λ, ∇Im λ⟩/‖∇Im λ‖² the
/// Lagrangian gradient is g = ∇Re λ − ν∇Im λ; the step is the BFGS direction Hg projected
/// in H's metric on the tangent {⟨∇Im λ, d⟩ = 0} of the free variables, limited to a trust
/// radius, followed by a restoration. Returns the best certified direction and its λ > 0.
fn real_ascent(
    m: MatRef<'_, c64>,
    s: &BlockStructure,
    dir: Dir,
    st: &LowerSettings,
    evals: &mut usize,
) -> Result<Option<(Dir, f64)>, MuError> {
    let Some((mut dir, mut t, _)) = restore(m, s, dir, None, None, st, evals)? else {
        return Ok(None);
    };
    let n = s.len();
    let mut radius: f64 = 0.25;
    let mut h = vec![0.0; n * n];
    let mut fresh = true;
    let mut last_free: Vec<bool> = Vec::new();
    for _ in 0..st.ascent_max_iter {
        let gr: Vec<f64> = t.grad.iter().map(|g| g.re).collect();
        let free = free_mask(&dir, &gr);
        if free != last_free {
            fresh = true;
            last_free = free.clone();
        }
        if fresh {
            h.iter_mut().for_each(|v| *v = 0.0);
            for i in 0..n {
                h[i * n + i] = 1.0;
            }
        }
        let mask = |v: Vec<f64>| -> Vec<f64> {
            v.into_iter()
                .zip(&free)
                .map(|(x, f)| if *f { x } else { 0.0 })
                .collect()
        };
        let gr = mask(gr);
        let gi = mask(t.grad.iter().map(|g| g.im).collect());
        let hv = |v: &[f64]| -> Vec<f64> {
            (0..n)
                .map(|i| {
                    if !free[i] {
                        return 0.0;
                    }
                    (0..n)
                        .filter(|&j| free[j])
                        .map(|j| h[i * n + j] * v[j])
                        .sum()
                })
                .collect()
        };
        let nn = kernels::dot(&gi, &gi);
        let nu = if nn > 0.0 {
            kernels::dot(&gr, &gi) / nn
        } else {
            0.0
        };
        let gl: Vec<f64> = gr.iter().zip(&gi).map(|(a, b)| a - nu * b).collect();
        let hg = hv(&gl);
        let hgi = hv(&gi);
        let den = kernels::dot(&gi, &hgi);
        let c = if den > 0.0 {
            kernels::dot(&gi, &hg) / den
        } else {
            0.0
        };
        let d: Vec<f64> = hg.iter().zip(&hgi).map(|(a, b)| a - c * b).collect();
        let dmax = d.iter().fold(0.0f64, |a, x| a.max(x.abs()));
        if dmax <= 0.0 || kernels::dot(&d, &gl) <= 0.0 {
            if fresh {
                break;
            }
            fresh = true;
            continue;
        }
        let mut improved = false;
        let mut accepted = false;
        let scale0 = if dmax > radius { radius / dmax } else { 1.0 };
        let mut sc = scale0;
        let mut halvings = 0;
        while sc * dmax >= st.min_step && halvings <= st.max_halvings {
            halvings += 1;
            let step: Vec<f64> = d.iter().map(|x| x * sc).collect();
            let trial = moved(&dir, s, &step);
            let pred = t.lambda + t.grad.iter().zip(&step).map(|(g, dx)| g * *dx).sum::<c64>();
            if let Some((nd, nt, corr)) = restore(m, s, trial, Some(pred), Some(&t), st, evals)? {
                if nt.lambda.re > t.lambda.re {
                    let gain = (nt.lambda.re - t.lambda.re) / t.lambda.re;
                    // BFGS on −L with the new multiplier in both gradients
                    let sv: Vec<f64> = step.iter().zip(&corr).map(|(a, b)| a + b).collect();
                    let gr2 = mask(nt.grad.iter().map(|g| g.re).collect());
                    let gi2 = mask(nt.grad.iter().map(|g| g.im).collect());
                    let nn2 = kernels::dot(&gi2, &gi2);
                    let nu2 = if nn2 > 0.0 {
                        kernels::dot(&gr2, &gi2) / nn2
                    } else {
                        0.0
                    };
                    let yv: Vec<f64> = (0..n)
                        .map(|i| -((gr2[i] - nu2 * gi2[i]) - (gr[i] - nu2 * gi[i])))
                        .collect();
                    let sy = kernels::dot(&sv, &yv);
                    if sy > 0.0 {
                        if fresh {
                            let sc0 = sy / kernels::dot(&yv, &yv);
                            for i in 0..n {
                                for j in 0..n {
                                    h[i * n + j] = if i == j { sc0 } else { 0.0 };
                                }
                            }
                        }
                        let rho = 1.0 / sy;
                        let hy: Vec<f64> = (0..n)
                            .map(|i| (0..n).map(|j| h[i * n + j] * yv[j]).sum())
                            .collect();
                        let yhy = kernels::dot(&yv, &hy);
                        for i in 0..n {
                            for j in 0..n {
                                h[i * n + j] += -rho * (sv[i] * hy[j] + hy[i] * sv[j])
                                    + (rho * rho * yhy + rho) * sv[i] * sv[j];
                            }
                        }
                        fresh = false;
                    }
                    dir = nd;
                    t = nt;
                    accepted = true;
                    improved = gain > st.ascent_tol;
                    if sc == scale0 {
                        radius = (radius * 2.0).min(1.0);
                    }
                    break;
                }
            }
            sc *= 0.5;
            radius = radius.min(sc * dmax).max(st.min_step);
        }
        if !accepted && !fresh {
            // the quasi-Newton model misled; retry once from the gradient
            fresh = true;
            continue;
        }
        if !improved {
            break;
        }
    }
    let lam = t.lambda.re;
    Ok(Some((dir, lam)))
}

/// Lower bound for Q, searching on a scaled `m` = D_L Q D_R⁻¹ (same μ, same Δ) with seeds
/// `(a, w)` (Q-output and Q-input side vectors, e.g. σ̄'s singular vectors of m).
fn lower_scaled(
    q: MatRef<'_, c64>,
    m: MatRef<'_, c64>,
    s: &BlockStructure,
    st: &LowerSettings,
    seeds: &[(Vec<c64>, Vec<c64>)],
    warm: Option<&CMat>,
    upper: f64,
) -> Result<LowerBound, MuError> {
    let enough = upper * (1.0 - st.gap_tol);
    let done = |best: &Option<(f64, CMat)>| best.as_ref().is_some_and(|(b, _)| *b >= enough);
    let good = upper * (1.0 - st.restart_gap);
    let good_enough = |best: &Option<(f64, CMat)>| best.as_ref().is_some_and(|(b, _)| *b >= good);
    let n_seeds = seeds.len() + usize::from(warm.is_some());
    let mut rng = ChaCha8Rng::seed_from_u64(st.seed);
    let (nr, nc) = s.q_shape();
    let mut evals = 0usize;
    let mut best: Option<(f64, CMat)> = None;
    let consider = |cand: CMat, best: &mut Option<(f64, CMat)>| -> Result<(), MuError> {
        if let Some(lb) = verify(q, &cand, &st.check_tol)? {
            if best.as_ref().is_none_or(|(b, _)| lb > *b) {
                *best = Some((lb, cand));
            }
        }
        Ok(())
    };
    let mut starts: Vec<(Vec<c64>, Vec<c64>)> = seeds.to_vec();
    for _ in 0..st.restarts {
        starts.push((random_unit(&mut rng, nr), random_unit(&mut rng, nc)));
    }
    if !s.has_real() {
        let mut warm_seed = None;
        if let Some(wd) = warm {
            let dir = dir_from_delta(wd, s)?;
            if let Some((_, c)) = certify_complex(m, s, &dir.parts)? {
                // continue the power iteration from the warm Δ's eigenvectors
                let mu = m * &c;
                let e = kernels::eig_lr(mu.as_ref())?;
                let k = chosen_index(&e.values, Some(c64::new(1.0, 0.0)));
                let a: Vec<c64> = (0..nr).map(|i| e.right[(i, k)]).collect();
                let y: Vec<c64> = (0..nr).map(|i| e.left[(i, k)]).collect();
                warm_seed = Some((a, matvec_adj(m, &y)));
                consider(c, &mut best)?;
            }
        }
        if let Some(ws) = warm_seed {
            starts.insert(0, ws);
        }
        for (k, (a, w)) in starts.into_iter().enumerate() {
            if done(&best) || (k >= n_seeds && good_enough(&best)) {
                break;
            }
            let (parts, it) = power_iteration(m, s, a, w, st);
            evals += it;
            if let Some((_, c)) = certify_complex(m, s, &parts)? {
                consider(c, &mut best)?;
            }
        }
    } else {
        let mut dirs: Vec<Dir> = Vec::new();
        if let Some(wd) = warm {
            dirs.push(dir_from_delta(wd, s)?);
        }
        for (a, w) in seeds {
            let (parts, it) = power_iteration(m, s, a.clone(), w.clone(), st);
            evals += it;
            let u = s.assemble_complexified(&parts)?;
            let mu = m * &u;
            let vals = kernels::eigvals(mu.as_ref())?;
            if let Some(l) = vals
                .into_iter()
                .max_by(|x, y| x.norm().total_cmp(&y.norm()))
            {
                if l.norm() > 0.0 {
                    dirs.push(dir_from_complex(&parts, s, l.conj() / l.norm()));
                }
            }
        }
        let n_det = dirs.len();
        for _ in 0..st.restarts {
            dirs.push(random_dir(&mut rng, s));
        }
        let n_planned = dirs.len();
        // the fallback directions, drawn after the planned ones so that those do not
        // depend on `restarts_if_none`, and tried only when the planned ones found nothing
        for _ in 0..st.restarts_if_none {
            dirs.push(random_dir(&mut rng, s));
        }
        let mut fallback = false;
        for (k, dir) in dirs.into_iter().enumerate() {
            if k == n_planned {
                fallback = best.is_none();
            }
            if done(&best)
                || (k >= n_det && k < n_planned && good_enough(&best))
                || (k >= n_planned && !fallback)
            {
                break;
            }
            if let Some((d, lam)) = real_ascent(m, s, dir, st, &mut evals)? {
                if lam > 0.0 {
                    let cand = &d.matrix(s) * faer::Scale(c64::new(1.0 / lam, 0.0));
                    consider(cand, &mut best)?;
                }
            }
        }
    }
    Ok(match best {
        Some((b, d)) => LowerBound {
            bound: b,
            perturbation: Some(d),
            iterations: evals,
            status: SolveStatus::Converged,
        },
        None => LowerBound {
            bound: 0.0,
            perturbation: None,
            iterations: evals,
            status: SolveStatus::Stalled,
        },
    })
}

/// The lower bound on Q itself (seeded by σ̄(Q)'s singular vectors and the warm Δ).
pub fn lower(
    q: MatRef<'_, c64>,
    s: &BlockStructure,
    settings: &MuSettings,
    warm: Option<&WarmStart>,
) -> Result<LowerBound, MuError> {
    s.validate_q(q)?;
    lower_from(q, q, s, &settings.lower, warm, f64::INFINITY)
}

/// The lower bound of Q seeded by the singular vectors of σ̄(`scaled`) (e.g. the optimally
/// D-scaled Q, whose vectors are closer to a destabilising Δ's) and the warm Δ, no higher
/// than `upper` (see [`lower_scaled`]).
pub(crate) fn lower_from(
    q: MatRef<'_, c64>,
    scaled: MatRef<'_, c64>,
    s: &BlockStructure,
    settings: &LowerSettings,
    warm: Option<&WarmStart>,
    upper: f64,
) -> Result<LowerBound, MuError> {
    let seed = kernels::sigma_max_vectors(scaled)?;
    lower_scaled(
        q,
        scaled,
        s,
        settings,
        &[(seed.u, seed.v)],
        warm.and_then(|w| w.perturbation.as_ref()),
        upper,
    )
}
