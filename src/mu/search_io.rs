//! What the upper-bound searches (the methods in [`super::bfgs`] and [`super::centers`])
//! take from and give back to the bounds that run them ([`super::dscale`],
//! [`super::mixed`]): the starts of the optimal-D search and its result, the central points
//! kept for warm starts, the parameter layout of the D–G bound's G̃ and its certificate,
//! the bound recomputed on Q from the D and G̃ found.

use faer::{c64, MatRef};

use super::scaling::{self, upper_inverse, GScalings, Scalings};
use super::structure::BlockStructure;
use super::{MuError, SolveStatus, UpperBound, WarmStart};
use crate::linalg::kernels;
use crate::linalg::CMat;

/// The optimal-D search's result: the bound with its scaled matrix (whose singular vectors
/// seed the lower bound) and D's factors (the D–G search's start).
pub(crate) struct DOptimum {
    pub bound: UpperBound,
    /// D_L Q D_R⁻¹ at the returned D
    pub scaled: CMat,
    /// the returned D as upper-triangular factors (for warm-starting the D–G search)
    pub factors: Vec<CMat>,
}

impl DOptimum {
    /// The best of the scalings of `bounds` (σ̄(D Q D⁻¹) recomputed for each) in the place
    /// of the optimal-D search's result, with status `NotRun`.
    pub fn best_of(
        q: MatRef<'_, c64>,
        s: &BlockStructure,
        bounds: &[&UpperBound],
    ) -> Result<Self, MuError> {
        let mut best: Option<Self> = None;
        for b in bounds {
            let scaled = b.d.apply(q, s)?;
            let bound = kernels::sigma_max(scaled.as_ref())?;
            if best.as_ref().is_some_and(|o| o.bound.bound <= bound) {
                continue;
            }
            let factors =
                b.d.blocks
                    .iter()
                    .map(scaling::factor_from_any)
                    .collect::<Result<_, _>>()?;
            best = Some(Self {
                bound: UpperBound {
                    bound,
                    status: SolveStatus::NotRun,
                    center: None,
                    ..(*b).clone()
                },
                scaled,
                factors: normalized(factors),
            });
        }
        best.ok_or(MuError::NoConvergence {
            what: "scalings to start from",
            size: 0,
        })
    }
}

/// Where the optimal-D search may start: the cold D's (computed from Q itself: Osborne's,
/// Perron's), then the warm ones (the previous upper bound's and the previous optimal
/// complex D, then those of its `ahead`), each with the bound σ̄(D Q D⁻¹) it proved where it
/// was computed, if known; and the central points of the previous optimal-D searches.
pub(crate) struct DStarts<'a> {
    pub ds: Vec<(&'a Scalings, Option<f64>)>,
    /// How many of `ds` are cold.
    pub n_cold: usize,
    pub centers: Vec<&'a CentralPoint>,
}

impl<'a> DStarts<'a> {
    /// The starts from `cold` and from `warm`, whose D's are checked against the structure.
    pub fn new(
        cold: &[&'a Scalings],
        warm: Option<&'a WarmStart>,
        s: &BlockStructure,
    ) -> Result<Self, MuError> {
        if let Some(w) = warm {
            w.check(s)?;
        }
        let mut ds: Vec<_> = cold.iter().map(|&d| (d, None)).collect();
        let mut centers = Vec::new();
        for w in warm.into_iter().flat_map(WarmStart::candidates) {
            centers.extend(w.center_complex.as_ref());
            // `d` proved `upper` as a σ̄ bound only when it is not a D–G bound's D
            if let Some(d) = &w.d {
                ds.push((d, w.upper.filter(|_| w.g.is_none())));
            }
            if let Some(d) = &w.d_complex {
                ds.push((d, w.upper_complex));
            }
        }
        Ok(Self {
            ds,
            n_cold: cold.len(),
            centers,
        })
    }

    /// Each start's D as normalized upper-triangular factors R with their inverses, beside
    /// its index in `ds` and the bound it proved; a start without finite factors is skipped.
    pub fn factors(&self) -> impl Iterator<Item = (usize, Option<f64>, Vec<CMat>, Vec<CMat>)> + '_ {
        self.ds.iter().enumerate().filter_map(|(k, &(d, proved))| {
            let rs: Vec<CMat> = d
                .blocks
                .iter()
                .map(scaling::factor_from_any)
                .collect::<Result<_, MuError>>()
                .ok()?;
            let rs = normalized(rs);
            if rs.iter().any(|r| !r.norm_max().is_finite()) {
                return None;
            }
            let ri = rs.iter().map(scaling::upper_inverse).collect();
            Some((k, proved, rs, ri))
        })
    }
}

/// Divide all blocks by the last block's (0, 0) entry (real positive for our factors).
pub(crate) fn normalized(rs: Vec<CMat>) -> Vec<CMat> {
    let c = rs.last().map_or(1.0, |r| r[(0, 0)].re);
    if c.is_nan() || c <= 0.0 {
        return rs;
    }
    rs.into_iter()
        .map(|r| &r * faer::Scale(c64::new(1.0 / c, 0.0)))
        .collect()
}

/// A point on a solve's path of centers, kept for the next warm start: X = DᴴD (one block
/// per structure block) and G (D–G only, in Q's units: the LMI
/// Qᴴ X Q + j(G Q − Qᴴ G) ⪯ λ X) at the analytic center of the level λ = λ_max (1 + gap).
///
/// Why: a warm start from the neighbour's optimum lies on the boundary of its level set,
/// and the method of centers first spends ~20 Newton steps moving away from it (the first
/// centerings, on a 23×23 `[11,1,1,5,5]` sweep at 1000-point spacing). The neighbour's
/// center at a small gap is nearly central for the new point at the same relative gap, so
/// the search starts there with its first centering almost done.
///
/// A re-solve at the same point (a D–K loop sweeping again, Q a little changed) is better
/// served by the center where the search claimed convergence, kept in `last`: the search
/// starts there when its first level is no higher, at a relative gap of half the
/// tolerance (or its own gap, if smaller) or [`WARM_GAP_FACTOR`] times how much its λ_max
/// moved, whichever is larger, and not at all once that reaches `warm_start_gap`. With Q
/// unchanged it is nearly centred, and a re-solve takes a fraction of the Newton steps
/// (`tests/mu_sweep.rs` counts them).
///
/// [`WARM_GAP_FACTOR`]: super::centers::WARM_GAP_FACTOR
#[derive(Debug, Clone)]
pub struct CentralPoint {
    pub x: Vec<CMat>,
    pub g: Option<Vec<CMat>>,
    /// (λ_k − λ_max)/λ_max at the point, λ = β².
    pub gap: f64,
    /// λ_max (β², on Q) at the point where it was kept (for `last` points only).
    pub lambda_max: Option<f64>,
    /// The same search's last center (see above).
    pub last: Option<Box<CentralPoint>>,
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
        for (&(_, _, o), m) in self.blocks.iter().zip(gs) {
            pack_hermitian(m, &mut p[o..]);
        }
        p
    }
}

/// The r² real parameters of an r×r Hermitian block into `out[..r²]`: the diagonal, then
/// (Re, Im) of each entry above it, row by row. Of a slightly non-Hermitian matrix (a warm
/// start) its Hermitian part.
pub(crate) fn pack_hermitian(m: &CMat, out: &mut [f64]) {
    let r = m.nrows();
    for k in 0..r {
        out[k] = m[(k, k)].re;
    }
    let mut idx = r;
    for k in 0..r {
        for l in k + 1..r {
            let z = (m[(k, l)] + m[(l, k)].conj()) * 0.5;
            out[idx] = z.re;
            out[idx + 1] = z.im;
            idx += 2;
        }
    }
}

/// The (Σ rows)×(Σ cols) block-diagonal embedding of the G̃ blocks.
pub(crate) fn embed(s: &BlockStructure, gp: &GParam, gs: &[CMat]) -> CMat {
    GScalings {
        blocks: gs.to_vec(),
    }
    .embed_with(s, &gp.blocks.iter().map(|b| b.0).collect::<Vec<_>>())
}

/// The Hermitian matrix NᴴN + j(G N − Nᴴ Gᴴ). [`HeldScaling::hermitian`] forms the same
/// matrix for held scalings in another order, jG̃N − j(G̃N)ᴴ with its diagonal made real:
/// one code for both would change the last bits of every bound of one of the two paths
/// (docs/synthesis.md, 2026-12-25).
///
/// [`HeldScaling::hermitian`]: super::scaling::HeldScaling::hermitian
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
