//! Bringing Q into the range where the bounds are computed. μ is positively homogeneous,
//! μ_Δ(cQ) = c μ_Δ(Q) for c > 0 (det(I − cQ·Δ/c) = det(I − QΔ) in seed Eq. (2b)), and so is
//! every bound here, with the certificates transformed as
//!
//! Δ(cQ) = Δ(Q)/c,  D(cQ) = D(Q),  G(cQ) = c G(Q)  (from Qᴴ X_L Q + j(GQ − QᴴGᴴ) ⪯ β² X_R,
//! divided by c²),  λ = β² → c² λ.
//!
//! The bound searches square Q (QᴴQ, λ = β²), so their entries must stay well inside the
//! f64 range: at |q| ≈ 1e308 an SVD overflows and at 1e-300 β² underflows to 0 (the upper
//! bound then read 0). A Q whose largest entry lies outside [2^−[`RANGE_LOG2`],
//! 2^[`RANGE_LOG2`]] is multiplied by c = 2^−e (e the binary exponent of its largest
//! |Re|, |Im|), which is exact in floating point, its bounds are computed, and they are
//! multiplied back by 2^e. Inside that range nothing is changed: the searches carry a few
//! absolute constants (the bound on G̃, the zero margin of the D–G bound), so an exact
//! power-of-two scaling there could move results at their tolerances.

use faer::{c64, MatRef};

use super::scaling::GScalings;
use super::search_io::CentralPoint;
use super::{MuBounds, MuError, WarmStart};
use crate::linalg::CMat;

/// Q is rescaled when its largest entry exceeds 2^RANGE_LOG2 (≈ 1.1e12) or lies below
/// 2^−RANGE_LOG2 (≈ 9.1e-13). Inside, squares stay above 1e-24 and below 1e24, far from
/// underflow and overflow, and every matrix of the existing tests and problems lies there.
pub const RANGE_LOG2: i32 = 40;

/// 2^k for k in [−1022, 1023], exactly.
fn pow2(k: i32) -> f64 {
    debug_assert!((-1022..=1023).contains(&k));
    f64::from_bits(((1023 + k) as u64) << 52)
}

/// x·2^k, in steps that keep every intermediate normal where the result is: exact unless
/// the result underflows to a subnormal or overflows.
pub(crate) fn times_pow2(x: f64, k: i32) -> f64 {
    let mut y = x;
    let mut left = k;
    while left != 0 {
        let step = left.clamp(-1000, 1000);
        y *= pow2(step);
        left -= step;
    }
    y
}

fn scale_mat(m: &CMat, k: i32) -> CMat {
    scaled_q(m.as_ref(), k)
}

fn all_finite(m: &CMat) -> bool {
    crate::linalg::first_non_finite(m.as_ref()).is_none()
}

/// The binary exponent e of Q's largest |Re| or |Im| when that lies outside the range of
/// the module doc (None inside it, and for Q = 0). Q must be finite.
pub fn out_of_range_exponent(q: MatRef<'_, c64>) -> Option<i32> {
    let mut m = 0.0_f64;
    for j in 0..q.ncols() {
        for i in 0..q.nrows() {
            m = m.max(q[(i, j)].re.abs()).max(q[(i, j)].im.abs());
        }
    }
    if m == 0.0 || !m.is_finite() {
        return None;
    }
    // log2 is exact enough for this: any power of two near m will do
    let e = m.log2().floor() as i32;
    (e.abs() > RANGE_LOG2).then_some(e)
}

/// Q·2^k, exactly (up to entries that fall below the normal range, < 2^−1022 of the
/// largest after the scaling).
pub fn scaled_q(q: MatRef<'_, c64>, k: i32) -> CMat {
    CMat::from_fn(q.nrows(), q.ncols(), |i, j| {
        let z = q[(i, j)];
        c64::new(times_pow2(z.re, k), times_pow2(z.im, k))
    })
}

/// A central point of Q's search as one of 2^k Q's: X unchanged, G·2^k, λ·2^2k. A part
/// that leaves the f64 range is dropped (it only speeds up a search).
fn scaled_center(c: &CentralPoint, k: i32) -> Option<CentralPoint> {
    let g = match &c.g {
        Some(g) => {
            let g: Vec<CMat> = g.iter().map(|b| scale_mat(b, k)).collect();
            if !g.iter().all(all_finite) {
                return None;
            }
            Some(g)
        }
        None => None,
    };
    Some(CentralPoint {
        x: c.x.clone(),
        g,
        gap: c.gap,
        lambda_max: c
            .lambda_max
            .map(|l| times_pow2(l, 2 * k))
            .filter(|l| l.is_finite() && *l > 0.0),
        last: c
            .last
            .as_ref()
            .and_then(|l| scaled_center(l, k))
            .map(Box::new),
    })
}

fn scaled_g(g: &GScalings, k: i32) -> GScalings {
    GScalings {
        blocks: g.blocks.iter().map(|b| scale_mat(b, k)).collect(),
    }
}

/// The warm start with its Δ brought into range when it lies outside it (a Δ of 1e308
/// from a Q of 1e-308 at the previous frequency): the lower bound reads only its direction,
/// and the structure check squares it. None when nothing needs to change.
pub fn warm_delta_in_range(w: &WarmStart) -> Option<WarmStart> {
    let e = out_of_range_exponent(w.perturbation.as_ref()?.as_ref())?;
    let mut out = w.clone();
    out.perturbation = w.perturbation.as_ref().map(|p| scale_mat(p, -e));
    Some(out)
}

/// A warm start for Q as one for 2^k Q (see the module doc); parts that leave the f64
/// range are dropped.
pub fn scaled_warm(w: &WarmStart, k: i32) -> WarmStart {
    let g =
        w.g.as_ref()
            .map(|g| scaled_g(g, k))
            .filter(|g| g.blocks.iter().all(all_finite));
    let fin = |x: Option<f64>| x.map(|v| times_pow2(v, k)).filter(|v| v.is_finite());
    WarmStart {
        d: w.d.clone(),
        d_complex: w.d_complex.clone(),
        // a G from another scale is no start without its D, nor D–G without its G
        g,
        perturbation: w
            .perturbation
            .as_ref()
            .map(|p| scale_mat(p, -k))
            .filter(all_finite),
        upper: fin(w.upper),
        upper_complex: fin(w.upper_complex),
        center: w.center.as_ref().and_then(|c| scaled_center(c, k)),
        center_complex: w.center_complex.as_ref().and_then(|c| scaled_center(c, k)),
        ahead: w.ahead.as_ref().map(|a| Box::new(scaled_warm(a, k))),
    }
}

/// The bounds of Q as those of 2^k Q (see the module doc). A figure or certificate that
/// leaves the f64 range is an error that says how to rescale.
pub fn scaled_bounds(b: MuBounds, k: i32) -> Result<MuBounds, MuError> {
    let s = |x: f64| times_pow2(x, k);
    let out = MuBounds {
        lower: s(b.lower),
        upper: s(b.upper),
        upper_complex: s(b.upper_complex),
        upper_osborne: s(b.upper_osborne),
        upper_perron: s(b.upper_perron),
        sigma_max: s(b.sigma_max),
        perturbation: b.perturbation.as_ref().map(|p| scale_mat(p, -k)),
        d: b.d,
        g: b.g.as_ref().map(|g| scaled_g(g, k)),
        d_complex: b.d_complex,
        mixed_bound: b.mixed_bound,
        center: b.center.as_ref().and_then(|c| scaled_center(c, k)),
        center_complex: b.center_complex.as_ref().and_then(|c| scaled_center(c, k)),
        status: b.status,
        solve_time_s: b.solve_time_s,
    };
    // 2^k times a figure of the scaled Q (≤ its σ̄ times the Perron factor, all < 2^60)
    let figures = [
        ("σ̄(Q)", out.sigma_max, b.sigma_max),
        ("the Perron upper bound", out.upper_perron, b.upper_perron),
        (
            "the Osborne upper bound",
            out.upper_osborne,
            b.upper_osborne,
        ),
        (
            "the complex upper bound",
            out.upper_complex,
            b.upper_complex,
        ),
        ("the upper bound", out.upper, b.upper),
        ("the lower bound", out.lower, b.lower),
    ];
    for (what, v, scaled) in figures {
        if !v.is_finite() {
            return Err(MuError::OutOfRange {
                what,
                log2: scaled.log2() + f64::from(k),
                advice: "divide the matrices by a power of ten (for example 1e10) and multiply \
                         the bounds by it",
            });
        }
    }
    let g_ok = out
        .g
        .as_ref()
        .is_none_or(|g| g.blocks.iter().all(all_finite));
    if !g_ok {
        return Err(MuError::OutOfRange {
            what: "the G scaling of the D–G bound",
            log2: f64::from(k),
            advice: "divide the matrices by a power of ten (for example 1e10) and multiply \
                     the bounds by it",
        });
    }
    if let Some(p) = &out.perturbation {
        if !all_finite(p) {
            return Err(MuError::OutOfRange {
                what: "σ̄ of the destabilising Δ (1/lower)",
                log2: -out.lower.log2(),
                advice: "multiply the matrices by a power of ten (for example 1e10) and divide \
                         the bounds by it",
            });
        }
    }
    Ok(out)
}
