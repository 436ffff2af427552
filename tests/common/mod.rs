//! Shared helpers of the μ tests: seeded random matrices and structures, and the checks
//! every result must pass.
#![allow(dead_code)]

pub mod axis;

use hsv_synth::linalg::{self, c64, CMat, Tolerance};
use hsv_synth::mu::{Block, BlockStructure, MuBounds};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

pub fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

/// Entries with independent standard-ish real and imaginary parts.
pub fn rand_mat(rng: &mut ChaCha8Rng, r: usize, c: usize) -> CMat {
    CMat::from_fn(r, c, |_, _| {
        c64::new(rng.gen::<f64>() * 2.0 - 1.0, rng.gen::<f64>() * 2.0 - 1.0)
    })
}

/// A random invertible matrix, well conditioned enough for invariance checks.
pub fn rand_invertible(rng: &mut ChaCha8Rng, n: usize) -> CMat {
    let mut m = rand_mat(rng, n, n);
    for i in 0..n {
        m[(i, i)] += c64::new(2.0 * n as f64, 0.0);
    }
    m
}

/// A random unitary matrix (Q factor of a random matrix).
pub fn rand_unitary(rng: &mut ChaCha8Rng, n: usize) -> CMat {
    let m = rand_mat(rng, n, n);
    let qr = m.qr();
    qr.compute_Q()
}

pub fn rand_block(rng: &mut ChaCha8Rng, max: usize) -> Block {
    let size = 1 + rng.gen_range(0..max.max(1));
    match rng.gen_range(0..3) {
        0 => Block::RealScalar { repeat: size },
        1 => Block::ComplexScalar { repeat: size },
        _ => Block::FullComplex {
            rows: size,
            cols: 1 + rng.gen_range(0..max.max(1)),
        },
    }
}

/// A random structure: mostly small (1–4 blocks of size ≤ 3); `large` gives up to 30 rows.
pub fn rand_structure(rng: &mut ChaCha8Rng, large: bool) -> BlockStructure {
    let (nblocks, max) = if large {
        (rng.gen_range(3..8), 6)
    } else {
        (rng.gen_range(1..5), 3)
    };
    let mut blocks: Vec<Block> = Vec::new();
    let (mut r, mut c) = (0, 0);
    for _ in 0..nblocks {
        let b = rand_block(rng, max);
        if r + b.rows() > 30 || c + b.cols() > 30 {
            break;
        }
        r += b.rows();
        c += b.cols();
        blocks.push(b);
    }
    if blocks.is_empty() {
        blocks.push(Block::ComplexScalar { repeat: 1 });
    }
    BlockStructure::new(blocks).unwrap()
}

pub fn sigma_max(m: &CMat) -> f64 {
    linalg::sigma_max(m.as_ref()).unwrap()
}

/// σ̄(D_L Q D_R⁻¹) from the reported scalings.
pub fn scaled_sigma(q: &CMat, s: &BlockStructure, b: &MuBounds) -> f64 {
    let m = b.d.apply(q.as_ref(), s).unwrap();
    sigma_max(&m)
}

/// min_i |1 − λ_i(QΔ)|.
pub fn det_distance(q: &CMat, delta: &CMat) -> f64 {
    let qd = q * delta;
    linalg::eigenvalues(qd.as_ref())
        .unwrap()
        .iter()
        .map(|l| (c64::new(1.0, 0.0) - l).norm())
        .fold(f64::INFINITY, f64::min)
}

/// The invariants every result must satisfy; returns a description of the first failure.
pub fn check_bounds(
    q: &CMat,
    s: &BlockStructure,
    b: &MuBounds,
    tol: Tolerance,
) -> Result<(), String> {
    let le = |a: f64, c: f64| a <= c + tol.bound(c);
    let all = [
        b.lower,
        b.upper,
        b.upper_complex,
        b.upper_osborne,
        b.upper_perron,
        b.sigma_max,
    ];
    if all.iter().any(|x| !x.is_finite() || *x < 0.0) {
        return Err(format!("non-finite or negative bound: {all:?}"));
    }
    if !le(b.lower, b.upper) {
        return Err(format!("lower {} > upper {}", b.lower, b.upper));
    }
    if !le(b.upper, b.upper_complex) {
        return Err(format!(
            "upper {} > upper_complex {}",
            b.upper, b.upper_complex
        ));
    }
    if !le(b.upper_complex, b.upper_osborne) {
        return Err(format!(
            "upper_complex {} > osborne {}",
            b.upper_complex, b.upper_osborne
        ));
    }
    if !le(b.upper_complex, b.upper_perron) {
        return Err(format!(
            "upper_complex {} > perron {}",
            b.upper_complex, b.upper_perron
        ));
    }
    match &b.g {
        None => {
            let sd = scaled_sigma(q, s, b);
            if !tol.close(sd, b.upper) {
                return Err(format!("σ̄(DQD⁻¹) = {sd} but upper = {}", b.upper));
            }
        }
        Some(_) => {
            let lam = lmi_lambda_max(q, s, b);
            let beta2 = b.upper * b.upper;
            if lam > beta2 + tol.bound(beta2.max(b.sigma_max * b.sigma_max * 1e-6)) {
                return Err(format!("D–G LMI violated: λ_max = {lam} > β² = {beta2}"));
            }
        }
    }
    match &b.perturbation {
        None => {
            if b.lower != 0.0 {
                return Err("lower > 0 without a perturbation".into());
            }
        }
        Some(d) => {
            let sig = sigma_max(d);
            if !tol.close(1.0 / sig, b.lower) {
                return Err(format!("1/σ̄(Δ) = {} but lower = {}", 1.0 / sig, b.lower));
            }
            let defect = s.structure_defect(d.as_ref());
            if defect > 1e-12 * sig.max(1.0) {
                return Err(format!("Δ is off the structure by {defect}"));
            }
            let dist = det_distance(q, d);
            if dist > 1e-7 {
                return Err(format!("min |1 − λ(QΔ)| = {dist}"));
            }
        }
    }
    Ok(())
}

fn block_diag(s: &BlockStructure, blocks: &[CMat], left: bool) -> CMat {
    let (r, c) = s.q_shape();
    let n = if left { r } else { c };
    let mut d = CMat::zeros(n, n);
    for (i, b) in s.blocks().iter().enumerate() {
        let range = if left { s.q_rows(i) } else { s.q_cols(i) };
        let blk = &blocks[i];
        if b.is_scalar() {
            for x in 0..range.len() {
                for y in 0..range.len() {
                    d[(range.start + x, range.start + y)] = blk[(x, y)];
                }
            }
        } else {
            for k in range {
                d[(k, k)] = blk[(0, 0)];
            }
        }
    }
    d
}

/// λ_max(D_R⁻ᴴ (Qᴴ D_LᴴD_L Q + j(GQ − QᴴGᴴ)) D_R⁻¹), which the D–G bound says is ≤ β²;
/// built here from the reported D and G independently of the library's own algebra.
pub fn lmi_lambda_max(q: &CMat, s: &BlockStructure, b: &MuBounds) -> f64 {
    use faer::linalg::solvers::DenseSolveCore;
    let dl = block_diag(s, &b.d.blocks, true);
    let dr = block_diag(s, &b.d.blocks, false);
    let g = b.g.as_ref().unwrap().embed(s);
    let dlq = &dl * q;
    let a = dlq.adjoint() * &dlq;
    let gq = &g * q;
    let j = c64::new(0.0, 1.0);
    let x = CMat::from_fn(a.nrows(), a.ncols(), |r, c| {
        a[(r, c)] + j * (gq[(r, c)] - gq[(c, r)].conj())
    });
    let dri = dr.partial_piv_lu().inverse();
    let y = &(dri.adjoint() * &x) * &dri;
    let h = CMat::from_fn(y.nrows(), y.ncols(), |r, c| {
        (y[(r, c)] + y[(c, r)].conj()) * 0.5
    });
    h.self_adjoint_eigenvalues(faer::Side::Lower)
        .unwrap()
        .into_iter()
        .fold(f64::NEG_INFINITY, f64::max)
}
