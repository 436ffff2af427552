//! The scalings of the upper bounds: D in the commutant of Δ (an invertible r×r block per
//! repeated scalar, d·I per full block), applied as D_L Q D_R⁻¹ (see `structure`), and G,
//! Hermitian and nonzero only on the real blocks, for the mixed bound
//! Qᴴ D_LᴴD_L Q + j(G Q − Qᴴ Gᴴ) − β² D_RᴴD_R ⪯ 0 (G placed as a (Σ rows)×(Σ cols) block
//! diagonal, which is square on the real blocks, where it lives).
//!
//! Flat layout (the `d` and `g` lists of the `mu` JSON output): block after block, the
//! block's matrix entries row-major, each as its real part followed by its imaginary part.
//! A full block or a 1×1 scalar block gives `[d, 0]`; a repeated scalar of size r gives 2r²
//! numbers. `g` lists the real blocks only, in structure order.
//!
//! Scalings found at one point prove a bound at any other: [`HeldScaling`] holds them
//! fixed, with G̃ = D⁻ᴴ G D⁻¹, and evaluates h(Q; D, G̃) = λ_max(NᴴN + j(G̃N − NᴴG̃)),
//! N = D Q D⁻¹ (the D–K iteration's held bound).

use faer::linalg::solvers::DenseSolveCore;
use faer::{c64, MatRef};

use crate::linalg::CMat;

use super::structure::BlockStructure;
use super::{MuBounds, MuError};

/// D scalings, one invertible block per structure block (r×r for a repeated scalar, 1×1 for
/// a full block), normalised so the last block's (0, 0) entry is 1. The optimal-D and D–G
/// bounds return upper-triangular blocks with positive diagonal (see `dscale`); only DᴴD
/// matters for σ̄(D_L Q D_R⁻¹).
#[derive(Debug, Clone, PartialEq)]
pub struct Scalings {
    pub blocks: Vec<CMat>,
}

/// G scalings of the mixed bound, one Hermitian r×r block per real block, in structure
/// order, in the coordinates of the LMI with the reported D (see the module doc).
#[derive(Debug, Clone, PartialEq)]
pub struct GScalings {
    pub blocks: Vec<CMat>,
}

fn flat(blocks: &[CMat]) -> Vec<f64> {
    let mut out = Vec::new();
    for b in blocks {
        for i in 0..b.nrows() {
            for j in 0..b.ncols() {
                out.push(b[(i, j)].re);
                out.push(b[(i, j)].im);
            }
        }
    }
    out
}

impl GScalings {
    /// The flat list of the JSON output (see the module doc).
    pub fn flat(&self) -> Vec<f64> {
        flat(&self.blocks)
    }
    /// The (Σ rows)×(Σ cols) block-diagonal G of the LMI.
    pub fn embed(&self, s: &BlockStructure) -> CMat {
        let real: Vec<usize> = (0..s.len()).filter(|&i| s.blocks()[i].is_real()).collect();
        self.embed_with(s, &real)
    }

    /// As `embed`, with the structure indices of the blocks given.
    pub(crate) fn embed_with(&self, s: &BlockStructure, at: &[usize]) -> CMat {
        let (r, c) = s.delta_shape();
        let mut g = CMat::zeros(r, c);
        for (gb, &i) in self.blocks.iter().zip(at) {
            let (r0, c0) = (s.q_cols(i).start, s.q_rows(i).start);
            for jj in 0..gb.ncols() {
                for ii in 0..gb.nrows() {
                    g[(r0 + ii, c0 + jj)] = gb[(ii, jj)];
                }
            }
        }
        g
    }
}

impl Scalings {
    /// D = I.
    pub fn identity(s: &BlockStructure) -> Self {
        Self {
            blocks: s
                .blocks()
                .iter()
                .map(|b| {
                    let r = b.scaling_dim();
                    CMat::from_fn(r, r, |i, j| c64::new(if i == j { 1.0 } else { 0.0 }, 0.0))
                })
                .collect(),
        }
    }
    /// d_i I on every block (the Perron and Osborne scalings).
    pub fn from_diagonal(s: &BlockStructure, d: &[f64]) -> Self {
        let last = *d.last().unwrap_or(&1.0);
        Self {
            blocks: s
                .blocks()
                .iter()
                .zip(d)
                .map(|(b, &di)| {
                    let r = b.scaling_dim();
                    CMat::from_fn(r, r, |i, j| {
                        c64::new(if i == j { di / last } else { 0.0 }, 0.0)
                    })
                })
                .collect(),
        }
    }
    /// The flat list of the JSON output (see the module doc).
    pub fn flat(&self) -> Vec<f64> {
        flat(&self.blocks)
    }
    /// Check the blocks fit the structure and are finite.
    pub fn check(&self, s: &BlockStructure) -> Result<(), MuError> {
        if self.blocks.len() != s.len() {
            return Err(MuError::WarmStart {
                reason: format!(
                    "{} D blocks for {} structure blocks",
                    self.blocks.len(),
                    s.len()
                ),
            });
        }
        for (i, (b, blk)) in self.blocks.iter().zip(s.blocks()).enumerate() {
            let r = blk.scaling_dim();
            if b.nrows() != r || b.ncols() != r {
                return Err(MuError::WarmStart {
                    reason: format!("D block {i} is {}×{}, needs {r}×{r}", b.nrows(), b.ncols()),
                });
            }
            if crate::linalg::first_non_finite(b.as_ref()).is_some() {
                return Err(MuError::WarmStart {
                    reason: format!("D block {i} holds a non-finite entry"),
                });
            }
        }
        Ok(())
    }
    /// D_L Q D_R⁻¹.
    pub fn apply(&self, q: MatRef<'_, c64>, s: &BlockStructure) -> Result<CMat, MuError> {
        let inv: Vec<CMat> = self
            .blocks
            .iter()
            .map(|b| {
                let upper = (0..b.ncols())
                    .all(|j| (j + 1..b.nrows()).all(|i| b[(i, j)] == c64::new(0.0, 0.0)));
                if upper {
                    upper_inverse(b)
                } else {
                    b.partial_piv_lu().inverse()
                }
            })
            .collect();
        Ok(scale(q, s, &self.blocks, &inv))
    }
}

/// R⁻¹ of an upper-triangular R with nonzero diagonal (the form of the D blocks the
/// optimal-D and D–G bounds return), by back substitution.
pub(crate) fn upper_inverse(r: &CMat) -> CMat {
    let n = r.nrows();
    let mut inv = CMat::zeros(n, n);
    for j in 0..n {
        // solve R x = e_j by back substitution
        for i in (0..=j).rev() {
            let mut acc = if i == j {
                c64::new(1.0, 0.0)
            } else {
                c64::new(0.0, 0.0)
            };
            for k in i + 1..=j {
                acc -= r[(i, k)] * inv[(k, j)];
            }
            inv[(i, j)] = acc / r[(i, i)];
        }
    }
    inv
}

/// D_L Q D_R⁻¹ given the blocks D_i and their inverses.
pub(crate) fn scale(q: MatRef<'_, c64>, s: &BlockStructure, d: &[CMat], dinv: &[CMat]) -> CMat {
    let (nr, nc) = (q.nrows(), q.ncols());
    // T = Q D_R⁻¹, column block by column block
    let mut t = CMat::zeros(nr, nc);
    for (j, b) in s.blocks().iter().enumerate() {
        let cols = s.q_cols(j);
        if b.is_scalar() && b.scaling_dim() > 1 {
            let di = &dinv[j];
            let r = di.nrows();
            for (lc, c) in cols.clone().enumerate() {
                for k in 0..r {
                    let f = di[(k, lc)];
                    if f == c64::new(0.0, 0.0) {
                        continue;
                    }
                    let src = cols.start + k;
                    for i in 0..nr {
                        t[(i, c)] += q[(i, src)] * f;
                    }
                }
            }
        } else {
            let f = dinv[j][(0, 0)];
            for c in cols {
                for i in 0..nr {
                    t[(i, c)] = q[(i, c)] * f;
                }
            }
        }
    }
    // M = D_L T, row block by row block
    let mut m = CMat::zeros(nr, nc);
    for (i, b) in s.blocks().iter().enumerate() {
        let rows = s.q_rows(i);
        if b.is_scalar() && b.scaling_dim() > 1 {
            let di = &d[i];
            let r = di.nrows();
            for c in 0..nc {
                for (lr, row) in rows.clone().enumerate() {
                    let mut acc = c64::new(0.0, 0.0);
                    for k in 0..r {
                        acc += di[(lr, k)] * t[(rows.start + k, c)];
                    }
                    m[(row, c)] = acc;
                }
            }
        } else {
            let f = d[i][(0, 0)];
            for c in 0..nc {
                for row in rows.clone() {
                    m[(row, c)] = t[(row, c)] * f;
                }
            }
        }
    }
    m
}

/// An upper-triangular R with RᴴR = DᴴD (Cholesky of DᴴD), for warm starts.
pub(crate) fn factor_from_any(d: &CMat) -> Result<CMat, MuError> {
    let n = d.nrows();
    let p = d.adjoint() * d;
    let llt = p.llt(faer::Side::Lower).map_err(|_| MuError::WarmStart {
        reason: "a D block is singular".to_string(),
    })?;
    let l = llt.L();
    Ok(CMat::from_fn(n, n, |i, j| {
        if i <= j {
            l[(j, i)].conj()
        } else {
            c64::new(0.0, 0.0)
        }
    }))
}

/// The congruence Aᴴ B A (G in LMI coordinates from G̃ and D, and back), block by block
/// on a search's factors. [`HeldScaling::g_scalings`] forms the same G on a dense D in
/// another order, (Dᴴ G̃) D: one code for both would change the last bits of one of them.
pub(crate) fn congruence(a: &CMat, b: &CMat) -> CMat {
    let ab = b * a;
    a.adjoint() * &ab
}

/// Scalings held fixed at one frequency: D (block diagonal, the bound's D blocks and
/// d·I on a full block), D⁻¹ and G̃ = D⁻ᴴ G D⁻¹, with the bound they prove on any Q,
///
///   h(Q; D, G̃) = λ_max(Nᴴ N + j(G̃ N − Nᴴ G̃)),   N = D Q D⁻¹,
///
/// μ̄(Q)² ≤ h(Q; D, G̃) for every D and G̃: scalings found at one point or frequency prove
/// a bound at any other. The D–K iteration holds them in its K step and dense check.
#[allow(non_snake_case)]
#[derive(Debug, Clone)]
pub struct HeldScaling {
    pub D: CMat,
    pub Dinv: CMat,
    pub Gt: CMat,
}

#[allow(non_snake_case)]
impl HeldScaling {
    /// From the bounds of one frequency (the D–G scalings when present, else D with G = 0).
    pub fn of(b: &MuBounds, s: &BlockStructure) -> Self {
        Self::relaxed(b, s, 1.0)
    }

    /// As [`Self::of`] with G scaled by `g_factor`.
    pub fn relaxed(b: &MuBounds, s: &BlockStructure, g_factor: f64) -> Self {
        let n = s.q_shape().0;
        let mut D = CMat::zeros(n, n);
        for (i, blk) in b.d.blocks.iter().enumerate() {
            let rows = s.q_rows(i);
            let r = blk.nrows();
            for a in 0..r {
                for c in 0..r {
                    D[(rows.start + a, rows.start + c)] = blk[(a, c)];
                }
            }
            if r == 1 && rows.len() > 1 {
                for a in rows.clone() {
                    D[(a, a)] = blk[(0, 0)];
                }
            }
        }
        let Dinv = D.partial_piv_lu().inverse();
        let G = match &b.g {
            Some(g) => g.embed(s),
            None => CMat::zeros(n, n),
        };
        let Gt = Dinv.adjoint() * &G * &Dinv * faer::Scale(c64::new(g_factor, 0.0));
        // Hermitian to round-off; make it exactly so
        let Gt = CMat::from_fn(n, n, |i, j| (Gt[(i, j)] + Gt[(j, i)].conj()) * 0.5);
        Self { D, Dinv, Gt }
    }

    /// The same D with G̃ scaled by `t`.
    pub fn with_g_scaled(&self, t: f64) -> Self {
        Self {
            D: self.D.clone(),
            Dinv: self.Dinv.clone(),
            Gt: &self.Gt * faer::Scale(c64::new(t, 0.0)),
        }
    }

    /// The Hermitian matrix H = Nᴴ N + j(G̃ N − Nᴴ G̃) (its diagonal exactly real) and
    /// N = D Q D⁻¹. The search's certificate (`search_io::lmi_matrix`) forms the same matrix
    /// in another order, j(G̃N − (G̃N)ᴴ); one code for both would change the last bits of
    /// one of them.
    pub fn hermitian(&self, Q: &CMat) -> (CMat, CMat) {
        let N = &self.D * Q * &self.Dinv;
        let j = c64::new(0.0, 1.0);
        let GN = &self.Gt * &N;
        let n = N.nrows();
        let NN = N.adjoint() * &N;
        let H = CMat::from_fn(n, n, |a, b| {
            let h = NN[(a, b)] + j * GN[(a, b)] - j * GN[(b, a)].conj();
            if a == b {
                c64::new(h.re, 0.0)
            } else {
                h
            }
        });
        (H, N)
    }

    /// h(Q), the top eigenvector v of the Hermitian matrix and N = D Q D⁻¹.
    pub fn bound(&self, Q: &CMat) -> Result<(f64, Vec<c64>, CMat), crate::linalg::LinalgError> {
        let (H, N) = self.hermitian(Q);
        let n = N.nrows();
        let e = H.self_adjoint_eigen(faer::Side::Lower).map_err(|_| {
            crate::linalg::LinalgError::NoConvergence {
                what: "Hermitian eigendecomposition",
                rows: n,
                cols: n,
            }
        })?;
        let top = n - 1;
        let h = e.S()[top].re;
        let v = (0..n).map(|i| e.U()[(i, top)]).collect();
        Ok((h, v, N))
    }

    /// G = Dᴴ G̃ D, the G of the LMI with this D, as one r×r block per real block of `s`
    /// (structure order, as [`GScalings`]).
    pub fn g_scalings(&self, s: &BlockStructure) -> GScalings {
        let g = self.D.adjoint() * &self.Gt * &self.D;
        GScalings {
            blocks: (0..s.len())
                .filter(|&i| s.blocks()[i].is_real())
                .map(|i| {
                    let rows = s.q_rows(i);
                    CMat::from_fn(rows.len(), rows.len(), |a, c| {
                        g[(rows.start + a, rows.start + c)]
                    })
                })
                .collect(),
        }
    }
}
