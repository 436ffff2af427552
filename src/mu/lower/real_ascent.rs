//! The lower bound's search on structures with real blocks: for a direction Δ₀ (real
//! δ_i ∈ [−1, 1], complex blocks of norm 1 with a free phase θ_i), a *real* eigenvalue λ of
//! QΔ₀ gives Δ = Δ₀/λ with det(I − QΔ) = 0 and σ̄(Δ) = 1/λ, so μ ≥ λ. One eigenvalue is
//! tracked from matrix to matrix by inverse iteration, with its derivatives
//! dλ = yᴴQ dΔ₀ x / yᴴx; Newton steps of minimum norm on Im λ = 0 keep it on the real axis
//! (the restoration), and Re λ is climbed along its gradient projected on the tangent of
//! that constraint and on the box, by a reduced quasi-Newton method with a trust radius
//! whose steps are accepted only if the restored λ grew.

use faer::{c64, MatRef};

use super::{normalize_real, Dir, LowerSettings};
use crate::linalg::kernels::{self, matvec, matvec_adj, norm};
use crate::linalg::CMat;
use crate::mu::structure::{Block, BlockStructure, DeltaPart};
use crate::mu::MuError;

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
/// eigen-decomposition: with six, the fallback is rare and the LUs spent are no more than
/// with three (docs/performance.md, "Why the μ settings have their values").
const INVERSE_STEPS: usize = 6;

/// The eigentriple (λ, x, y) of `a` near σ by inverse iteration from the right and left
/// vectors x₀, y₀ of a nearby matrix, λ = yᴴ a x / yᴴ x, the first step shifted by σ and
/// the next ones by the last λ (two-sided Rayleigh quotient iteration, which converges
/// where a shift fixed at the predicted σ often does not within the steps allowed); None
/// unless both residuals ‖a x − λ x‖, ‖aᴴ y − λ̄ y‖ fell to 16 ε ‖a‖_F within
/// [`INVERSE_STEPS`] steps.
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
pub(super) fn chosen_index(values: &[c64], target: Option<c64>) -> usize {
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
pub(super) fn real_ascent(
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
