//! The mixed real/complex D–G upper bound (Fan, Tits & Doyle 1991): μ(Q) ≤ β if there are D
//! in the commutant and G = Gᴴ, nonzero only on the real blocks, with
//!
//! Qᴴ D_LᴴD_L Q + j(G Q − Qᴴ Gᴴ) − β² D_RᴴD_R ⪯ 0
//!
//! (G is (Σ rows)×(Σ cols), block diagonal, square on the real blocks; for a square
//! structure this is the familiar Qᴴ P Q + j(GQ − QᴴG) − β² P ⪯ 0). Congruence with D_R⁻¹
//! turns it into λ_max(NᴴN + j(G̃N − NᴴG̃ᴴ)) ≤ β² with N = D_L Q D_R⁻¹ and
//! G̃ = D_R⁻ᴴ G D_L⁻¹ (the same structure as G), so
//!
//! upper = min over D, G̃ of √max(0, h),  h(D, G̃) = λ_max(NᴴN + j(G̃N − NᴴG̃ᴴ)).
//!
//! The search, by the method of [`MuSettings::upper_method`], starts from the optimal
//! complex D with G = 0, where h is the square of the complex bound. h < 0 proves μ = 0
//! (then upper = 0). The reported bound is recomputed from the returned D and G on Q itself.

use faer::{c64, MatRef};

use super::dscale::{self, DOptimum};
use super::scaling::{self, upper_inverse, GScalings, Scalings};
use super::structure::BlockStructure;
use super::{MuError, MuSettings, SolveStatus, UpperBound, WarmStart};
use crate::linalg::kernels;
use crate::linalg::CMat;

/// Settings of the D–G bound (those of its search are in [`MuSettings::upper_method`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MixedSettings {
    /// Compute the D–G bound for structures with real blocks (default true).
    pub enabled: bool,
    /// Stop as soon as h ≤ −zero_margin (default 1e-9): the LMI then holds with β = 0.
    pub zero_margin: f64,
}

impl Default for MixedSettings {
    fn default() -> Self {
        Self {
            enabled: true,
            zero_margin: 1e-9,
        }
    }
}

impl MixedSettings {
    pub fn validate(&self) -> Result<(), MuError> {
        if !(self.zero_margin.is_finite() && self.zero_margin >= 0.0) {
            return Err(MuError::Settings {
                field: "mixed.zero_margin",
                reason: "must be finite and ≥ 0".into(),
            });
        }
        Ok(())
    }
}

/// Parameter layout of the Hermitian G̃ blocks: per real block r diagonal entries, then
/// (re, im) of the strictly upper entries.
pub(crate) struct GParam {
    /// (structure block index, size, offset)
    pub blocks: Vec<(usize, usize, usize)>,
    pub len: usize,
}

impl GParam {
    pub(crate) fn new(s: &BlockStructure) -> Self {
        let mut blocks = Vec::new();
        let mut o = 0;
        for (i, b) in s.blocks().iter().enumerate() {
            if b.is_real() {
                let r = b.rows();
                blocks.push((i, r, o));
                o += r * r;
            }
        }
        Self { blocks, len: o }
    }
    /// Whether `g` has one r×r block per real block of the structure.
    pub(crate) fn fits(&self, g: &GScalings) -> bool {
        g.blocks.len() == self.blocks.len()
            && g.blocks
                .iter()
                .zip(&self.blocks)
                .all(|(m, &(_, r, _))| m.nrows() == r && m.ncols() == r)
    }
    /// G̃ = R⁻ᴴ G R⁻¹ on each real block, R the upper-triangular factor of its X = RᴴR
    /// (`rs` one per structure block).
    pub(crate) fn tilde(&self, rs: &[CMat], g: &[CMat]) -> Vec<CMat> {
        g.iter()
            .zip(&self.blocks)
            .map(|(gi, &(bi, _, _))| scaling::congruence(&upper_inverse(&rs[bi]), gi))
            .collect()
    }
    pub(crate) fn matrices(&self, p: &[f64]) -> Vec<CMat> {
        self.blocks
            .iter()
            .map(|&(_, r, o)| {
                let mut m = CMat::zeros(r, r);
                for k in 0..r {
                    m[(k, k)] = c64::new(p[o + k], 0.0);
                }
                let mut idx = o + r;
                for k in 0..r {
                    for l in k + 1..r {
                        m[(k, l)] = c64::new(p[idx], p[idx + 1]);
                        m[(l, k)] = c64::new(p[idx], -p[idx + 1]);
                        idx += 2;
                    }
                }
                m
            })
            .collect()
    }
    pub(crate) fn params_of(&self, gs: &[CMat]) -> Vec<f64> {
        let mut p = vec![0.0; self.len];
        for (&(_, r, o), m) in self.blocks.iter().zip(gs) {
            for k in 0..r {
                p[o + k] = m[(k, k)].re;
            }
            let mut idx = o + r;
            for k in 0..r {
                for l in k + 1..r {
                    // the Hermitian part of a possibly slightly non-Hermitian warm G
                    let z = (m[(k, l)] + m[(l, k)].conj()) * 0.5;
                    p[idx] = z.re;
                    p[idx + 1] = z.im;
                    idx += 2;
                }
            }
        }
        p
    }
}

/// The (Σ rows)×(Σ cols) block-diagonal embedding of the G̃ blocks.
pub(crate) fn embed(s: &BlockStructure, gp: &GParam, gs: &[CMat]) -> CMat {
    GScalings {
        blocks: gs.to_vec(),
    }
    .embed_with(s, &gp.blocks.iter().map(|b| b.0).collect::<Vec<_>>())
}

/// The Hermitian matrix NᴴN + j(G N − Nᴴ Gᴴ).
pub(crate) fn lmi_matrix(n: &CMat, g: &CMat) -> CMat {
    let gn = g * n;
    let nn = n.adjoint() * n;
    let j = c64::new(0.0, 1.0);
    CMat::from_fn(nn.nrows(), nn.ncols(), |a, b| {
        nn[(a, b)] + j * (gn[(a, b)] - gn[(b, a)].conj())
    })
}

/// The bound proven by D and G̃ (in Q's coordinates), recomputed on Q itself, with G
/// reported in the LMI coordinates of D.
pub(crate) fn certificate(
    q: MatRef<'_, c64>,
    s: &BlockStructure,
    gp: &GParam,
    d: Vec<CMat>,
    gprime: Vec<CMat>,
    iterations: usize,
    status: SolveStatus,
) -> Result<UpperBound, MuError> {
    let dsc = Scalings { blocks: d };
    let nq = dsc.apply(q, s)?;
    let xq = lmi_matrix(&nq, &embed(s, gp, &gprime));
    let (lam, _) = kernels::herm_max(xq.as_ref())?;
    let bound = lam.max(0.0).sqrt();
    let g_lmi: Vec<CMat> = gprime
        .iter()
        .zip(&gp.blocks)
        .map(|(m, &(bi, _, _))| scaling::congruence(&dsc.blocks[bi], m))
        .collect();
    Ok(UpperBound {
        center: None,
        bound,
        d: dsc,
        g: Some(GScalings { blocks: g_lmi }),
        iterations,
        status,
    })
}

/// The D–G bound started from the optimal complex D (`opt`); `warm` may carry a previous G.
pub(crate) fn upper_mixed_from(
    q: MatRef<'_, c64>,
    s: &BlockStructure,
    settings: &MuSettings,
    opt: &DOptimum,
    warm: Option<&WarmStart>,
) -> Result<UpperBound, MuError> {
    settings
        .upper_method
        .dg(q, s, opt, warm, settings.mixed.zero_margin)
}

/// The D–G bound of Q (computing the optimal complex D first); for a structure without real
/// blocks it is the complex bound. Same signature as the other bounds.
pub fn upper_mixed(
    q: MatRef<'_, c64>,
    s: &BlockStructure,
    settings: &MuSettings,
    warm: Option<&WarmStart>,
) -> Result<UpperBound, MuError> {
    s.validate_q(q)?;
    let o = super::osborne::osborne(q, s, settings, None)?;
    let p = super::perron::perron(q, s, settings, None)?;
    let opt = dscale::optimal_d_from(q, s, settings, &[&o.d, &p.d], warm)?;
    if !s.has_real() {
        return Ok(opt.bound);
    }
    let m = upper_mixed_from(q, s, settings, &opt, warm)?;
    Ok(if m.bound <= opt.bound.bound {
        m
    } else {
        opt.bound
    })
}
