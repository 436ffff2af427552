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
//!   box, with an adaptive step that is accepted only if the restored, certified λ grew
//!   (the file `real_ascent.rs`).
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

mod real_ascent;
use real_ascent::{chosen_index, real_ascent};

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
    /// only a full block needs.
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
