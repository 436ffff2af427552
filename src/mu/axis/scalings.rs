//! Fixed scalings (D, G) of the mixed bound as dense matrices on M's rows and columns.
//!
//! D = diag(D_i) is in the commutant of Δ (an invertible r×r block per repeated scalar,
//! d_i·I per full block; see [`crate::mu::structure`]), acting as D_L on M's rows and D_R
//! on its columns; the X of the inequality is DᴴD (X_L = D_LᴴD_L, X_R = D_RᴴD_R). G is
//! Hermitian on the real blocks and zero elsewhere, (Σ rows)×(Σ cols) as
//! [`GScalings::embed`] places it, in the coordinates of that inequality:
//!
//! Mᴴ X_L M + j(G M − Mᴴ Gᴴ) − β² X_R ≺ 0.
//!
//! Congruence with D_R⁻¹ turns it into NᴴN + j(G̃N − NᴴG̃ᴴ) − β² I ≺ 0 with N = D_L M D_R⁻¹
//! and G̃ = D_R⁻ᴴ G D_L⁻¹, the form every test here evaluates (it has the same inertia).

use faer::linalg::solvers::DenseSolveCore;
use faer::{c64, MatRef};

use crate::linalg::CMat;
use crate::mu::{BlockStructure, GScalings, Scalings};

use super::rounding::condition_number;
use super::AxisError;

/// (D, G) as given, with D_L, D_R⁻¹ and G̃ dense.
#[derive(Debug, Clone)]
pub struct FixedScalings {
    /// The D factors as given (only DᴴD matters).
    pub d: Scalings,
    /// The G blocks (Hermitian part of those given), None for G = 0.
    pub g: Option<GScalings>,
    /// D_L on M's rows, p×p.
    pub(super) dl: CMat,
    /// D_R⁻¹ on M's columns, m×m.
    pub(super) dr_inv: CMat,
    /// D_R, m×m.
    pub(super) dr: CMat,
    /// D_L⁻¹, p×p.
    pub(super) dl_inv: CMat,
    /// G̃ = D_R⁻ᴴ G D_L⁻¹, m×p (zero without G).
    pub(super) g_tilde: CMat,
    /// X_L = D_LᴴD_L, p×p.
    pub(super) xl: CMat,
    /// X_R = D_RᴴD_R, m×m.
    pub(super) xr: CMat,
    /// G embedded, m×p (zero without G).
    pub(super) g_full: CMat,
    /// max_i κ₂(D_i): the round-off of applying D or D⁻¹ grows with it.
    pub(super) kappa_d: f64,
}

/// How far from Hermitian (relative) a given G block may be: the searches return G as a
/// congruence Dᴴ G̃ D, Hermitian up to a few ulps.
const G_HERMITIAN_TOL: f64 = 1e-10;

impl FixedScalings {
    /// The scalings `d` (one block per structure block) and `g` (one Hermitian block per
    /// real block, structure order), checked against `s`.
    pub fn new(s: &BlockStructure, d: &Scalings, g: Option<&GScalings>) -> Result<Self, AxisError> {
        d.check(s).map_err(|e| AxisError::Scalings {
            reason: e.to_string(),
        })?;
        let g = g.map(|g| hermitian_g(s, g)).transpose()?;
        let (p, m) = s.q_shape();
        let mut dl = CMat::zeros(p, p);
        let mut dr = CMat::zeros(m, m);
        for (i, b) in s.blocks().iter().enumerate() {
            let di = &d.blocks[i];
            for (target, range) in [(&mut dl, s.q_rows(i)), (&mut dr, s.q_cols(i))] {
                for (a, ra) in range.clone().enumerate() {
                    for (bb, rb) in range.clone().enumerate() {
                        target[(ra, rb)] = if b.is_scalar() {
                            di[(a, bb)]
                        } else if a == bb {
                            di[(0, 0)]
                        } else {
                            c64::new(0.0, 0.0)
                        };
                    }
                }
            }
        }
        let mut kappa_d: f64 = 1.0;
        for di in &d.blocks {
            kappa_d = kappa_d.max(condition_number(di.as_ref())?);
        }
        if !kappa_d.is_finite() {
            return Err(AxisError::Scalings {
                reason: "D is singular".into(),
            });
        }
        let dr_inv = dr.partial_piv_lu().inverse();
        let dl_inv = dl.partial_piv_lu().inverse();
        let g_full = match &g {
            Some(g) => g.embed(s),
            None => CMat::zeros(m, p),
        };
        let g_tilde = dr_inv.adjoint() * &g_full * &dl_inv;
        let xl = dl.adjoint() * &dl;
        let xr = dr.adjoint() * &dr;
        Ok(Self {
            d: d.clone(),
            g,
            dl,
            dr_inv,
            dr,
            dl_inv,
            g_tilde,
            xl,
            xr,
            g_full,
            kappa_d,
        })
    }

    /// The point t of the segment from the complex-D scalings (D_c, G = 0) to the D–G ones
    /// (D, G): X_t = (1 − t)·D_cᴴD_c + t·DᴴD per block, G_t = t·G, D_t the upper Cholesky
    /// factor of X_t. The inequality is linear in (X, G) at a fixed β, so every point of
    /// the segment proves a level both ends prove; the point-optimal D–G scalings (t = 1)
    /// often lean on a large G̃ and hold on a sliver of frequency, a point inside holds
    /// wider.
    pub fn blend(
        s: &BlockStructure,
        d_complex: &Scalings,
        d: &Scalings,
        g: &GScalings,
        t: f64,
    ) -> Result<Self, AxisError> {
        d_complex.check(s).map_err(|e| AxisError::Scalings {
            reason: e.to_string(),
        })?;
        d.check(s).map_err(|e| AxisError::Scalings {
            reason: e.to_string(),
        })?;
        let mut blocks = Vec::with_capacity(d.blocks.len());
        for (dc, dd) in d_complex.blocks.iter().zip(&d.blocks) {
            let xc = dc.adjoint() * dc;
            let xd = dd.adjoint() * dd;
            let x = CMat::from_fn(xc.nrows(), xc.ncols(), |a, b| {
                xc[(a, b)] * (1.0 - t) + xd[(a, b)] * t
            });
            blocks.push(crate::mu::centers::factor_of_gram(&x).ok_or_else(|| {
                AxisError::Scalings {
                    reason: format!("the blend at t = {t} is not positive definite"),
                }
            })?);
        }
        let g_t = GScalings {
            blocks: g
                .blocks
                .iter()
                .map(|gb| gb * faer::Scale(c64::new(t, 0.0)))
                .collect(),
        };
        Self::new(s, &Scalings { blocks }, Some(&g_t))
    }

    /// D = I, G = 0: the scalings under which the test is the H∞ test σ̄(M) < β.
    pub fn identity(s: &BlockStructure) -> Result<Self, AxisError> {
        Self::new(s, &Scalings::identity(s), None)
    }

    /// N = D_L Q D_R⁻¹ of a matrix Q of M's shape.
    pub(super) fn scale(&self, q: MatRef<'_, c64>) -> CMat {
        &self.dl * q * &self.dr_inv
    }
}

/// The Hermitian part of each G block, after checking that it is Hermitian to round-off.
fn hermitian_g(s: &BlockStructure, g: &GScalings) -> Result<GScalings, AxisError> {
    let real: Vec<usize> = (0..s.len()).filter(|&i| s.blocks()[i].is_real()).collect();
    if g.blocks.len() != real.len() {
        return Err(AxisError::Scalings {
            reason: format!("{} G blocks for {} real blocks", g.blocks.len(), real.len()),
        });
    }
    let mut out = Vec::with_capacity(g.blocks.len());
    for (k, (gb, &i)) in g.blocks.iter().zip(&real).enumerate() {
        let r = s.blocks()[i].scaling_dim();
        if gb.nrows() != r || gb.ncols() != r {
            return Err(AxisError::Scalings {
                reason: format!(
                    "G block {k} is {}×{}, needs {r}×{r}",
                    gb.nrows(),
                    gb.ncols()
                ),
            });
        }
        if crate::linalg::first_non_finite(gb.as_ref()).is_some() {
            return Err(AxisError::Scalings {
                reason: format!("G block {k} holds a non-finite entry"),
            });
        }
        let h = CMat::from_fn(r, r, |a, b| (gb[(a, b)] + gb[(b, a)].conj()) * 0.5);
        let skew = (gb - &h).norm_l2();
        if skew > G_HERMITIAN_TOL * gb.norm_l2() {
            return Err(AxisError::Scalings {
                reason: format!("G block {k} is not Hermitian (‖G − Gᴴ‖/2 = {skew:e})"),
            });
        }
        out.push(h);
    }
    Ok(GScalings { blocks: out })
}
