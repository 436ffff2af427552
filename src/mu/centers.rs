//! The optimal-D and D–G upper bounds as a generalized eigenvalue problem (GEVP), solved by
//! the method of centers (Boyd & El Ghaoui 1993) with Newton steps on a log-det barrier.
//!
//! With X = DᴴD in the commutant (X_L, X_R its embeddings on Q's rows and columns, see
//! `structure`) and G Hermitian on the real blocks (G^♮ its transposed embedding, equal to
//! Gᴴ), the D–G condition Qᴴ X_L Q + j(G Q − Qᴴ G^♮) ⪯ λ X_R with λ = β² is linear in
//! v = (X, G) for fixed λ, and
//!
//! β² = min over v of λ_max(A(v), X_R(v)),  A(v) = Qᴴ X_L Q + j(G Q − Qᴴ G^♮)
//!
//! is a quasi-convex GEVP (G = 0 gives the optimal-D bound inf_D σ̄(DQD⁻¹)²). Method: for a
//! level λ_k above the optimum, compute (approximately) the analytic center v_k of
//!
//! S(v) = λ_k X_R − A(v) ≻ 0 (barrier weight w),  X_i ≻ 0 on complex blocks,
//! γ X_i ± G_i ≻ 0 on real blocks,  tr X_R = n (normalisation),
//!
//! by damped Newton with the equality constraint, then set
//! λ_{k+1} = λ_max(v_k) + θ (λ_k − λ_max(v_k)). v_k stays strictly feasible for λ_{k+1}, so
//! each centering is warm-started by the previous one, and λ_max(v_k) decreases to the
//! optimum of the restricted problem (linearly; weight w ≈ the other barriers' parameter
//! makes the rate a constant factor). Where that rate collapses, because the optimum is
//! approached only far away (G̃ of a real block growing without bound, λ_max then falling
//! by about one gap per level), each level also tries v_k + t(v_k − v_{k−1}) for t = 1, 2,
//! 4, … while λ_max keeps falling, and goes on from the best of them.
//!
//! Near an optimum where the top eigenvalue is multiple (4-fold on the random 23×23
//! `[11,1,1,5,5]` sweeps) the centers obey λ_max(v_k) − λ* ≈ ρ (λ_k − λ*) with ρ fixed by
//! the cluster (0.55–0.65 there for θ in 0.01–0.3 and w in 5–80; 0.82–0.86 where G̃ grows
//! without bound), so the update above gains only a factor ρ + θ(1 − ρ) per level. From
//! the first finished centering on, the levels therefore follow that model instead:
//! ρ = (λ_max(v_{k−1}) − λ_max(v_k))/(λ_{k−1} − λ_k) (a fixed guess at the first center),
//! λ* ≈ (λ_max(v_k) − ρ λ_k)/(1 − ρ), next level λ* + κ (λ_k − λ*) (κ =
//! [`CentersSettings::path_factor`]), started from a prediction of its center: along the
//! path's tangent dv/dλ = −H⁻¹ ∂_λ∇Φ (by conjugate gradients with the factored Hessian as
//! preconditioner) or along the secant through the last two centers, whichever is better
//! centred there. That level may lie below λ_max(v_k); it is used only if the predicted
//! point is strictly feasible there, which also proves that it lies above the optimum.
//! Convergence is claimed only at a finished centering. The bound |G̃| ≤ γ (in D-scaled
//! coordinates) keeps the set bounded; where it is active (on repeated real blocks whose
//! optimum is approached only as G̃ grows, as on the random 23×23 `[11,1,1,5,5]` sweeps)
//! the bound is merely less tight, never invalid, and a warm-started D–G search grows γ to
//! what its start needs.
//!
//! The barrier's Hessian is assembled without forming the constraint matrices per unknown:
//! every ∂S/∂v_p is a sum of terms c·U e_xy V with U ∈ {I, Qᴴ}, V ∈ {I, Q} and e_xy an
//! elementary matrix, so tr(W ∂S_p W ∂S_q) = Σ c c' (V W U')[y, x'] (V' W U)[y', x] reads
//! entries of W = S⁻¹, W Qᴴ, Q W and Q W Qᴴ: O(m²) for m unknowns after O(n³).
//!
//! Where there are many more unknowns than rows (m³ ≥ [`PCG_MIN_RATIO`]·n³, as with full
//! D and G blocks on repeated real scalars), most Newton steps neither assemble nor factor
//! H (O(m²) and O(m³)): consecutive Hessians are alike, so the step is found by projected
//! conjugate gradients preconditioned with the last factored H, each iteration one product
//! H d = w tr(∂S_p W S(d) W) + (local parts), read off like the gradient in O(n³ + m).
//! H is assembled and factored anew only when
//! [`PCG_MAX_ITER`] iterations do not reduce the preconditioned residual by [`PCG_TOL`]
//! (an inexact Newton method; the line search and the decrement test are unchanged).
//! Convergence, though, is claimed only where H was factored at the last level: a factor
//! from levels before can miss how flat the barrier has grown along a valley, and the small
//! decrement it gives then marks a point that is no center (on analyze's μ(Q22) at 0.75
//! rad/s, warm-started, "converged" 5.1e-7 above the LMI optimum; at 100 rad/s 2.4e-6
//! above a cold solve). Elsewhere the centering goes on from an exact Newton step.
//!
//! Only the returned X and G matter: the callers recompute the bound from them
//! (σ̄(D Q D⁻¹) by SVD, or λ_max of the congruent D–G matrix), never use λ_k.

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::{c64, Mat, MatRef, Par};

use super::kernels::{self, dot};
use super::scaling::Scalings;
use super::structure::BlockStructure;
use super::{MuError, SolveStatus};
use crate::linalg::CMat;

/// Settings of the method of centers (used when `MuSettings::upper_method` is
/// [`super::UpperMethod::Centers`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CentersSettings {
    /// Outer iterations (level updates) per bound (default 200).
    pub max_outer: usize,
    /// Newton steps per bound over all outer iterations (default 400).
    pub max_newton: usize,
    /// Newton steps per centering (default 12).
    pub max_newton_per_center: usize,
    /// Converged when λ_k − λ_max(v_k) ≤ rel_tol·λ_max(v_k) (default 1e-9; λ = β²).
    pub rel_tol: f64,
    /// Level update factor θ ∈ (0, 1) (default 0.1).
    pub theta: f64,
    /// Barrier weight of the level constraint relative to the other barriers' parameter
    /// (default 5). A heavier level barrier keeps the centers nearer the level set's
    /// boundary, away from where X ≻ 0 alone would put them, which saves Newton steps
    /// (measured in docs/performance.md).
    pub weight: f64,
    /// γ of |G̃| ≤ γ on the real blocks, relative to the starting bound (default 1e7). A
    /// warm-started D–G search raises it to twice the |G̃| of its start, up to 1e3 times
    /// this. The box costs tightness where it is active; from 1e7 on that cost is below
    /// 3e-8 on the cases of docs/performance.md.
    pub g_bound: f64,
    /// A centering stops when the squared Newton decrement is below this (default 0.1).
    pub newton_tol: f64,
    /// First level: λ₀ = λ_max(v₀)(1 + start_gap) (default 0.05).
    pub start_gap: f64,
    /// The largest first gap when v₀ is a warm start (the neighbouring frequency's optimum)
    /// and beats the cold starts (default 1e-3). The gap used is [`WARM_GAP_FACTOR`] times
    /// the relative change of the warm start's λ_max since it was computed (when that is
    /// known), at least [`WARM_GAP_FLOOR`]·rel_tol: the analytic center of a level far
    /// above a near-optimal v₀ throws its quality away, and from there the levels
    /// converge only linearly (about 11 Newton steps per decade).
    pub warm_start_gap: f64,
    /// The path point kept for the next warm start: the first center whose relative gap
    /// (λ_k − λ_max)/λ_max is at most this (default 1e-4; see [`CentralPoint`]).
    pub center_gap: f64,
    /// κ of the model-based level update (module doc): each level aims at κ times the
    /// previous distance to the estimated optimum (default 0.2; 0 turns the model off).
    /// Smaller κ moves the levels faster, too small ones overshoot into round-off; 0.2 was
    /// the cheapest measured (docs/performance.md).
    pub path_factor: f64,
}

impl Default for CentersSettings {
    fn default() -> Self {
        Self {
            max_outer: 200,
            max_newton: 400,
            max_newton_per_center: 12,
            rel_tol: 1e-9,
            theta: 0.1,
            weight: 5.0,
            g_bound: 1e7,
            newton_tol: 0.1,
            start_gap: 0.05,
            warm_start_gap: 1e-3,
            center_gap: 1e-4,
            path_factor: 0.2,
        }
    }
}

/// See [`CentersSettings::warm_start_gap`]: a warm start is assumed to be about as far
/// from the new optimum as its own λ_max moved, within this factor.
pub const WARM_GAP_FACTOR: f64 = 10.0;
/// See [`CentersSettings::warm_start_gap`].
pub const WARM_GAP_FLOOR: f64 = 100.0;

impl CentersSettings {
    /// The first level's relative gap for a warm start whose λ_max is `l_warm` now and was
    /// `l_proved` where it was computed (see [`Self::warm_start_gap`]).
    pub(crate) fn warm_gap(&self, l_warm: f64, l_proved: Option<f64>) -> f64 {
        let floor = (WARM_GAP_FLOOR * self.rel_tol).min(self.warm_start_gap);
        match l_proved {
            Some(lp) if lp > 0.0 && lp.is_finite() && l_warm.is_finite() => {
                (WARM_GAP_FACTOR * (l_warm / lp - 1.0).abs()).clamp(floor, self.warm_start_gap)
            }
            _ => self.warm_start_gap,
        }
    }

    pub fn validate(&self) -> Result<(), MuError> {
        let bad = |reason: &str| MuError::Settings {
            field: "centers",
            reason: reason.to_string(),
        };
        if self.max_outer == 0 || self.max_newton == 0 || self.max_newton_per_center == 0 {
            return Err(bad("iteration limits must be at least 1"));
        }
        if !(self.theta > 0.0 && self.theta < 1.0) {
            return Err(bad("theta must lie in (0, 1)"));
        }
        if !(self.path_factor >= 0.0 && self.path_factor < 1.0) {
            return Err(bad("path_factor must lie in [0, 1)"));
        }
        for (v, what) in [
            (self.rel_tol, "rel_tol"),
            (self.weight, "weight"),
            (self.g_bound, "g_bound"),
            (self.newton_tol, "newton_tol"),
            (self.start_gap, "start_gap"),
            (self.warm_start_gap, "warm_start_gap"),
            (self.center_gap, "center_gap"),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(bad(&format!("{what} must be finite and > 0")));
            }
        }
        Ok(())
    }
}

kernels::widest_simd! {
    /// [`Gevp::s_matrix`] in the widest vector instructions of this CPU.
    fn s_matrix_widest(g: &Gevp<'_>, z: &[c64], lam: f64) -> CMat => Gevp::s_matrix_portable
}

kernels::widest_simd! {
    /// [`Gevp::hessian`] in the widest vector instructions of this CPU.
    fn hessian_widest(
        g: &Gevp<'_>,
        cur: &Curvature,
        lam: f64,
        w: f64,
        work: &mut NewtonWork,
    ) => Gevp::hessian_portable
}

/// One term c·U e_xy V of ∂S/∂v (U = Qᴴ when `u`, V = Q when `v`; scaled by λ when `lam`).
#[derive(Clone, Copy)]
struct Term {
    coef: c64,
    lam: bool,
    u: bool,
    v: bool,
    x: usize,
    y: usize,
}

impl Term {
    /// The coefficient at level λ.
    fn at(&self, lam: f64) -> c64 {
        if self.lam {
            self.coef * lam
        } else {
            self.coef
        }
    }
}

/// The terms of a whole r×r block of unknowns: entry (a, b) has terms
/// c·U e_{xo+a, yo+b} V (a full block's single unknown is kept generic: `full`).
struct Group {
    off: usize,
    r: usize,
    full: bool,
    terms: Vec<BTerm>,
}

#[derive(Clone, Copy)]
struct BTerm {
    coef: c64,
    lam: bool,
    u: bool,
    v: bool,
    xo: usize,
    yo: usize,
}

/// How one real unknown enters the elementary entries (the complex entries z of the X and
/// G blocks): z = P v with P's coefficients 1 and ±i.
#[derive(Clone, Copy)]
enum Unknown {
    /// a diagonal entry of a Hermitian block, or a full block's scalar: z_e = v
    Diag(usize),
    /// the real part of an off-diagonal pair: z_a += v, z_b += v
    Re(usize, usize),
    /// the imaginary part of an off-diagonal pair: z_a += i v, z_b −= i v
    Im(usize, usize),
}

impl Unknown {
    /// Σ_e P_e x_e over the entries this unknown sets (a row of x·P).
    fn pick(self, x: &[c64]) -> c64 {
        match self {
            Unknown::Diag(e) => x[e],
            Unknown::Re(a, b) => x[a] + x[b],
            Unknown::Im(a, b) => {
                let d = x[a] - x[b];
                c64::new(-d.im, d.re)
            }
        }
    }
}

/// A small Hermitian constraint matrix C(v) ≻ 0 (block-local): C = Σ_parts coef·Z, Z the
/// r×r block of elementary entries at the part's offset (entry (a, b) at offset + a r + b).
struct Local {
    dim: usize,
    /// (offset, coef)
    parts: Vec<(usize, f64)>,
}

impl Local {
    /// out_e += c·tr(∂C/∂z_e Y) for the entries e of its parts (entry (a, b) of a part
    /// gets c·k·Y_ba): with Y = C⁻¹ and c = −1 the gradient of −ln det C, with
    /// Y = C⁻¹ C(d) C⁻¹ and c = 1 its Hessian times d.
    fn add_read_off(&self, y: &CMat, c: f64, out: &mut [c64]) {
        let r = self.dim;
        for &(o, k) in &self.parts {
            for a in 0..r {
                for b in 0..r {
                    out[o + a * r + b] += y[(b, a)] * (c * k);
                }
            }
        }
    }
}

/// The GEVP of one Q and structure.
pub(crate) struct Gevp<'a> {
    q: MatRef<'a, c64>,
    /// Q row-major (row y at y·ncols), for the row updates of `s_matrix`
    q_rows: Vec<c64>,
    s: &'a BlockStructure,
    /// per structure block: offset of X_i's unknowns
    x_off: Vec<usize>,
    /// (structure block, r, offset) of the G blocks
    g_blocks: Vec<(usize, usize, usize)>,
    /// number of real unknowns (= elementary entries)
    m: usize,
    terms: Vec<Vec<Term>>,
    groups: Vec<Group>,
    locals: Vec<Local>,
    /// real unknown → the elementary entries it sets
    pmap: Vec<Unknown>,
    /// the normalisation tr X_R = aᵀv
    norm_a: Vec<f64>,
}

const Z: c64 = c64 { re: 0.0, im: 0.0 };

fn block_dim(s: &BlockStructure, i: usize) -> usize {
    let b = s.blocks()[i];
    if b.is_scalar() {
        b.scaling_dim()
    } else {
        1
    }
}

impl<'a> Gevp<'a> {
    /// `with_g`: the D–G problem (G on the real blocks), else the optimal-D problem (real
    /// blocks treated as complex). `gamma` bounds |G̃|.
    pub fn new(q: MatRef<'a, c64>, s: &'a BlockStructure, with_g: bool, gamma: f64) -> Self {
        let mut x_off = Vec::new();
        let mut o = 0;
        for i in 0..s.len() {
            x_off.push(o);
            let r = block_dim(s, i);
            o += r * r;
        }
        let mut g_blocks = Vec::new();
        if with_g {
            for (i, b) in s.blocks().iter().enumerate() {
                if b.is_real() {
                    let r = b.rows();
                    g_blocks.push((i, r, o));
                    o += r * r;
                }
            }
        }
        let m = o;
        let mut terms: Vec<Vec<Term>> = vec![Vec::new(); m];
        let mut locals = Vec::new();
        let mut pmap = vec![Unknown::Diag(0); m];
        let mut norm_a = vec![0.0; m];
        let one = c64::new(1.0, 0.0);
        // the Hermitian parametrisation of an r×r block at offset o: r diagonal entries,
        // then (re, im) of each strictly upper entry; elementary (a, b) ↦ o + a r + b
        let herm_map = |pmap: &mut Vec<Unknown>, o: usize, r: usize| {
            for k in 0..r {
                pmap[o + k] = Unknown::Diag(o + k * r + k);
            }
            let mut idx = o + r;
            for k in 0..r {
                for l in k + 1..r {
                    pmap[idx] = Unknown::Re(o + k * r + l, o + l * r + k);
                    pmap[idx + 1] = Unknown::Im(o + k * r + l, o + l * r + k);
                    idx += 2;
                }
            }
        };
        for (i, b) in s.blocks().iter().enumerate() {
            let (rr, cc) = (s.q_rows(i), s.q_cols(i));
            let o = x_off[i];
            if b.is_scalar() {
                let r = b.scaling_dim();
                for a in 0..r {
                    for bb in 0..r {
                        terms[o + a * r + bb] = vec![
                            Term {
                                coef: one,
                                lam: true,
                                u: false,
                                v: false,
                                x: cc.start + a,
                                y: cc.start + bb,
                            },
                            Term {
                                coef: -one,
                                lam: false,
                                u: true,
                                v: true,
                                x: rr.start + a,
                                y: rr.start + bb,
                            },
                        ];
                    }
                }
                herm_map(&mut pmap, o, r);
                for k in 0..r {
                    norm_a[o + k] = 1.0;
                }
                let g = g_blocks.iter().find(|gb| gb.0 == i).copied();
                match g {
                    None => locals.push(Local {
                        dim: r,
                        parts: vec![(o, 1.0)],
                    }),
                    Some((_, _, og)) => {
                        for sign in [-1.0, 1.0] {
                            locals.push(Local {
                                dim: r,
                                parts: vec![(o, gamma), (og, sign)],
                            });
                        }
                    }
                }
            } else {
                let mut t: Vec<Term> = cc
                    .clone()
                    .map(|k| Term {
                        coef: one,
                        lam: true,
                        u: false,
                        v: false,
                        x: k,
                        y: k,
                    })
                    .collect();
                t.extend(rr.clone().map(|k| Term {
                    coef: -one,
                    lam: false,
                    u: true,
                    v: true,
                    x: k,
                    y: k,
                }));
                terms[o] = t;
                pmap[o] = Unknown::Diag(o);
                norm_a[o] = cc.len() as f64;
                locals.push(Local {
                    dim: 1,
                    parts: vec![(o, 1.0)],
                });
            }
        }
        let j = c64::new(0.0, 1.0);
        for &(i, r, o) in &g_blocks {
            let (r0, c0) = (s.q_rows(i).start, s.q_cols(i).start);
            for a in 0..r {
                for bb in 0..r {
                    terms[o + a * r + bb] = vec![
                        Term {
                            coef: -j,
                            lam: false,
                            u: false,
                            v: true,
                            x: c0 + a,
                            y: r0 + bb,
                        },
                        Term {
                            coef: j,
                            lam: false,
                            u: true,
                            v: false,
                            x: r0 + a,
                            y: c0 + bb,
                        },
                    ];
                }
            }
            herm_map(&mut pmap, o, r);
        }
        // groups: the blocks of unknowns with their block-level terms
        let mut groups = Vec::new();
        for (i, b) in s.blocks().iter().enumerate() {
            let (rr, cc) = (s.q_rows(i), s.q_cols(i));
            if b.is_scalar() {
                groups.push(Group {
                    off: x_off[i],
                    r: b.scaling_dim(),
                    full: false,
                    terms: vec![
                        BTerm {
                            coef: one,
                            lam: true,
                            u: false,
                            v: false,
                            xo: cc.start,
                            yo: cc.start,
                        },
                        BTerm {
                            coef: -one,
                            lam: false,
                            u: true,
                            v: true,
                            xo: rr.start,
                            yo: rr.start,
                        },
                    ],
                });
            } else {
                groups.push(Group {
                    off: x_off[i],
                    r: 1,
                    full: true,
                    terms: Vec::new(),
                });
            }
        }
        for &(i, r, o) in &g_blocks {
            let (r0, c0) = (s.q_rows(i).start, s.q_cols(i).start);
            groups.push(Group {
                off: o,
                r,
                full: false,
                terms: vec![
                    BTerm {
                        coef: -j,
                        lam: false,
                        u: false,
                        v: true,
                        xo: c0,
                        yo: r0,
                    },
                    BTerm {
                        coef: j,
                        lam: false,
                        u: true,
                        v: false,
                        xo: r0,
                        yo: c0,
                    },
                ],
            });
        }
        Self {
            q,
            q_rows: (0..q.nrows())
                .flat_map(|y| (0..q.ncols()).map(move |k| q[(y, k)]))
                .collect(),
            s,
            x_off,
            g_blocks,
            m,
            terms,
            groups,
            locals,
            pmap,
            norm_a,
        }
    }

    /// Elementary values z (the complex entries of the X and G blocks) of real unknowns v.
    fn elementary(&self, v: &[f64]) -> Vec<c64> {
        let mut z = vec![Z; self.m];
        for (pm, &x) in self.pmap.iter().zip(v) {
            match *pm {
                Unknown::Diag(e) => z[e].re += x,
                Unknown::Re(a, b) => {
                    z[a].re += x;
                    z[b].re += x;
                }
                Unknown::Im(a, b) => {
                    z[a].im += x;
                    z[b].im -= x;
                }
            }
        }
        z
    }

    /// S(v) = Σ_uv U B_uv V at level λ. The B's are block diagonal with at most Σ r_i²
    /// nonzeros, so B Q and Qᴴ B are accumulated entry by entry (O(nnz·n)) and only
    /// Qᴴ (B_qq Q) is a dense product.
    fn s_matrix(&self, z: &[c64], lam: f64) -> CMat {
        s_matrix_widest(self, z, lam)
    }

    #[inline(always)]
    fn s_matrix_portable(&self, z: &[c64], lam: f64) -> CMat {
        let (nr, nc) = (self.q.nrows(), self.q.ncols());
        let q_row = |y: usize| &self.q_rows[y * nc..(y + 1) * nc];
        let mut s = CMat::zeros(nc, nc);
        // row-major: the rows of B_iq Q (added to S at the end), and of B_qq Q
        let mut biq_q = vec![Z; nc * nc];
        let mut bqq_q = vec![Z; nr * nc];
        let mut any_qq = false;
        let axpy = |acc: &mut [c64], c: c64, x: &[c64]| {
            acc.iter_mut().zip(x).for_each(|(a, &x)| *a += c * x);
        };
        for (e, ts) in self.terms.iter().enumerate() {
            if z[e] == Z {
                continue;
            }
            for t in ts {
                let c = t.at(lam) * z[e];
                match (t.u, t.v) {
                    (false, false) => s[(t.x, t.y)] += c,
                    // (B_iq Q)[x, :] += c Q[y, :]
                    (false, true) => axpy(&mut biq_q[t.x * nc..(t.x + 1) * nc], c, q_row(t.y)),
                    // (Qᴴ B_qi)[:, y] += c Qᴴ[:, x] = c conj(Q[x, :])ᵀ
                    (true, false) => {
                        let col = s
                            .col_mut(t.y)
                            .try_as_col_major_mut()
                            .unwrap()
                            .as_slice_mut();
                        col.iter_mut()
                            .zip(q_row(t.x))
                            .for_each(|(a, &x)| *a += c * x.conj());
                    }
                    (true, true) => {
                        any_qq = true;
                        axpy(&mut bqq_q[t.x * nc..(t.x + 1) * nc], c, q_row(t.y));
                    }
                }
            }
        }
        if any_qq {
            let b = MatRef::from_row_major_slice(&bqq_q, nr, nc);
            s += self.q.adjoint() * b;
        }
        // exact Hermitian symmetry
        CMat::from_fn(nc, nc, |a, b| {
            (s[(a, b)] + biq_q[a * nc + b] + (s[(b, a)] + biq_q[b * nc + a]).conj()) * 0.5
        })
    }

    fn local_matrix(&self, l: &Local, z: &[c64]) -> CMat {
        let r = l.dim;
        let mut c = CMat::zeros(r, r);
        for &(o, k) in &l.parts {
            for a in 0..r {
                for b in 0..r {
                    c[(a, b)] += z[o + a * r + b] * k;
                }
            }
        }
        c
    }

    /// λ_max(A(v), X_R(v)) (+∞ when X_R is not positive definite).
    pub fn lambda_max(&self, v: &[f64]) -> Result<f64, MuError> {
        let z = self.elementary(v);
        let xr = self.s_matrix_xr(&z);
        let Some(l) = chol(xr) else {
            return Ok(f64::INFINITY);
        };
        let a = -self.s_matrix(&z, 0.0);
        // L⁻¹ A L⁻ᴴ
        let n = a.nrows();
        let mut li = CMat::identity(n, n);
        chol_lower_solve(&l, &mut li);
        let t = &li * &a * li.adjoint();
        let t = CMat::from_fn(n, n, |a, b| (t[(a, b)] + t[(b, a)].conj()) * 0.5);
        let (vals, _) = kernels::herm_eig(t.as_ref())?;
        Ok(vals[n - 1])
    }

    fn s_matrix_xr(&self, z: &[c64]) -> CMat {
        let nc = self.q.ncols();
        let mut xr = CMat::zeros(nc, nc);
        for (e, ts) in self.terms.iter().enumerate() {
            for t in ts {
                if t.lam {
                    xr[(t.x, t.y)] += t.coef * z[e];
                }
            }
        }
        CMat::from_fn(nc, nc, |a, b| (xr[(a, b)] + xr[(b, a)].conj()) * 0.5)
    }

    /// Barrier Φ = −w ln det S − Σ ln det C (+∞ outside the domain).
    fn barrier(&self, v: &[f64], lam: f64, w: f64) -> f64 {
        let z = self.elementary(v);
        let Some(ls) = chol(self.s_matrix(&z, lam)) else {
            return f64::INFINITY;
        };
        let mut phi = -w * logdet(&ls);
        for l in &self.locals {
            match chol(self.local_matrix(l, &z)) {
                Some(lc) => phi -= logdet(&lc),
                None => return f64::INFINITY,
            }
        }
        phi
    }

    /// Gradient of Φ at v and Φ(v) itself (the line search's reference, from the same
    /// factorizations), with what the second derivatives need; None outside the domain.
    fn gradient(&self, v: &[f64], lam: f64, w: f64) -> Option<(Vec<f64>, f64, Curvature)> {
        let z = self.elementary(v);
        let ls = chol(self.s_matrix(&z, lam))?;
        let mut phi = -w * logdet(&ls);
        let n = ls.nrows();
        let mut wm = CMat::identity(n, n);
        chol_solve(&ls, &mut wm);
        let mats = self.products(wm);
        let mut gh = self.read_off(&mats, lam, -w);
        let mut local_inv = Vec::with_capacity(self.locals.len());
        for l in &self.locals {
            let lc = chol(self.local_matrix(l, &z))?;
            phi -= logdet(&lc);
            let d = l.dim;
            let mut y = CMat::identity(d, d);
            chol_solve(&lc, &mut y);
            l.add_read_off(&y, -1.0, &mut gh);
            local_inv.push(y);
        }
        let g: Vec<f64> = self.pmap.iter().map(|pm| pm.pick(&gh).re).collect();
        Some((g, phi, Curvature { mats, local_inv }))
    }

    /// c·tr(∂S/∂z_e T) for every elementary entry e, read off the products of T: with
    /// T = W = S⁻¹ and c = −w the S part of the gradient, with T = W S(d) W and c = w that
    /// of H d.
    fn read_off(&self, t: &Products, lam: f64, c: f64) -> Vec<c64> {
        self.terms
            .iter()
            .map(|ts| {
                let mut acc = Z;
                for term in ts {
                    acc += term.at(lam) * t.at(term.v, term.u)[(term.y, term.x)];
                }
                acc * c
            })
            .collect()
    }

    /// [T, T Qᴴ, Q T, Q T Qᴴ] of a Hermitian T.
    fn products(&self, t: CMat) -> Products {
        let tqh = &t * self.q.adjoint();
        // T is Hermitian: Q T = (T Qᴴ)ᴴ
        let qt = tqh.adjoint().to_owned();
        let qtqh = self.q * &tqh;
        Products([t, tqh, qt, qtqh])
    }

    /// The Hessian of Φ at the point of `cur` into `work.h` (dense row-major m×m, upper
    /// triangle only).
    fn hessian(&self, cur: &Curvature, lam: f64, w: f64, work: &mut NewtonWork) {
        hessian_widest(self, cur, lam, w, work)
    }

    #[inline(always)]
    fn hessian_portable(&self, cur: &Curvature, lam: f64, w: f64, work: &mut NewtonWork) {
        let m = self.m;
        let mat = |v: bool, u: bool| cur.mats.at(v, u);
        let hh = &mut work.hh;
        hh.clear();
        hh.resize(m * m, Z);
        // the S part group pair by group pair: on two scalar groups the terms are
        // Kronecker products of sub-blocks of M(v, u)
        let ng = self.groups.len();
        for gi in 0..ng {
            for gj in gi..ng {
                let (ga, gb) = (&self.groups[gi], &self.groups[gj]);
                if ga.full || gb.full {
                    for e in ga.off..ga.off + ga.r * ga.r {
                        for f in gb.off..gb.off + gb.r * gb.r {
                            let mut acc = Z;
                            for t in &self.terms[e] {
                                for t2 in &self.terms[f] {
                                    acc += t.at(lam)
                                        * t2.at(lam)
                                        * mat(t.v, t2.u)[(t.y, t2.x)]
                                        * mat(t2.v, t.u)[(t2.y, t.x)];
                                }
                            }
                            hh[e * m + f] = acc * w;
                        }
                    }
                    continue;
                }
                let (ri, rj) = (ga.r, gb.r);
                for t in &ga.terms {
                    for t2 in &gb.terms {
                        let c1 = if t.lam { t.coef * lam } else { t.coef };
                        let c2 = if t2.lam { t2.coef * lam } else { t2.coef };
                        let cc = c1 * c2 * w;
                        let m1 = mat(t.v, t2.u);
                        let m2 = mat(t2.v, t.u);
                        for a in 0..ri {
                            let col = m2.col(t.xo + a);
                            let col =
                                &col.try_as_col_major().unwrap().as_slice()[t2.yo..t2.yo + rj];
                            for b in 0..ri {
                                let e = ga.off + a * ri + b;
                                let row = &mut hh[e * m..(e + 1) * m];
                                for c in 0..rj {
                                    let s1 = cc * m1[(t.yo + b, t2.xo + c)];
                                    let base = gb.off + c * rj;
                                    for (hd, &cd) in row[base..base + rj].iter_mut().zip(col) {
                                        *hd += s1 * cd;
                                    }
                                }
                            }
                        }
                    }
                }
            }
        }
        for gi in 0..ng {
            for gj in gi + 1..ng {
                let (ga, gb) = (&self.groups[gi], &self.groups[gj]);
                for e in ga.off..ga.off + ga.r * ga.r {
                    for f in gb.off..gb.off + gb.r * gb.r {
                        hh[f * m + e] = hh[e * m + f];
                    }
                }
            }
        }
        for (l, y) in self.locals.iter().zip(&cur.local_inv) {
            let d = l.dim;
            // ∂²(−ln det C)/∂z_ab ∂z_cd = Y_bc Y_da (Y = C⁻¹), the same for every pair of
            // parts up to the product of their coefficients
            let kron: Vec<c64> = (0..d * d)
                .flat_map(|ab| {
                    let (a, b) = (ab / d, ab % d);
                    (0..d * d).map(move |cd| y[(b, cd / d)] * y[(cd % d, a)])
                })
                .collect();
            for &(o, k) in &l.parts {
                for &(o2, k2) in &l.parts {
                    let kk = k * k2;
                    for ab in 0..d * d {
                        let row = &mut hh[(o + ab) * m + o2..(o + ab) * m + o2 + d * d];
                        for (h, &t) in row.iter_mut().zip(&kron[ab * d * d..(ab + 1) * d * d]) {
                            *h += t * kk;
                        }
                    }
                }
            }
        }
        let h = &mut work.h;
        h.clear();
        h.resize(m * m, 0.0);
        // H = Re(Pᵀ hh P) with P the map from real unknowns to elementary entries (its
        // coefficients are 1 and ±i, see `Unknown`), in two streaming passes: each row of
        // hh ← (row · P) in place, then H's rows from the rows of that
        let mut row = vec![Z; m];
        for e in 0..m {
            let hrow = &mut hh[e * m..(e + 1) * m];
            for (r, pm) in row.iter_mut().zip(&self.pmap) {
                *r = pm.pick(hrow);
            }
            hrow.copy_from_slice(&row);
        }
        let trow = |e: usize| &hh[e * m..(e + 1) * m];
        for p in 0..m {
            let hp = &mut h[p * m + p..(p + 1) * m];
            match self.pmap[p] {
                Unknown::Diag(e) => {
                    for (hq, t) in hp.iter_mut().zip(&trow(e)[p..]) {
                        *hq = t.re;
                    }
                }
                Unknown::Re(a, b) => {
                    for ((hq, ta), tb) in hp.iter_mut().zip(&trow(a)[p..]).zip(&trow(b)[p..]) {
                        *hq = ta.re + tb.re;
                    }
                }
                // Re(i·t_a − i·t_b)
                Unknown::Im(a, b) => {
                    for ((hq, ta), tb) in hp.iter_mut().zip(&trow(a)[p..]).zip(&trow(b)[p..]) {
                        *hq = tb.im - ta.im;
                    }
                }
            }
        }
    }

    /// H d for the Hessian H of Φ at the point of `cur`, without forming H: the S part is
    /// w tr(W S_p W S(d)) = w tr(S_p T) with T = W S(d) W, read off T's products like the
    /// gradient off W's; a local constraint adds tr(Y C_p Y C(d)), Y = C⁻¹. O(n³ + m).
    fn hessian_times(&self, cur: &Curvature, lam: f64, w: f64, d: &[f64]) -> Vec<f64> {
        let zd = self.elementary(d);
        let wm = cur.mats.at(false, false);
        let t = wm * self.s_matrix(&zd, lam) * wm;
        let tm = self.products(CMat::from_fn(t.nrows(), t.ncols(), |a, b| {
            (t[(a, b)] + t[(b, a)].conj()) * 0.5
        }));
        let mut hv = self.read_off(&tm, lam, w);
        for (l, y) in self.locals.iter().zip(&cur.local_inv) {
            l.add_read_off(&(y * self.local_matrix(l, &zd) * y), 1.0, &mut hv);
        }
        self.pmap.iter().map(|pm| pm.pick(&hv).re).collect()
    }

    /// The tangent dv/dλ of the path of centers at the center v of level λ (curvature
    /// `cur`): H dv = −∂_λ∇Φ on aᵀdv = 0, with ∂_λ∇Φ_p = w tr(W X_R W S_p) − w tr(W ∂X_R/∂v_p).
    fn tangent(
        &self,
        v: &[f64],
        cur: &Curvature,
        lam: f64,
        w: f64,
        pre: &Precond,
    ) -> Option<Vec<f64>> {
        let wm = cur.mats.at(false, false);
        let xr = self.s_matrix_xr(&self.elementary(v));
        let t = wm * &xr * wm;
        let tm = self.products(CMat::from_fn(t.nrows(), t.ncols(), |a, b| {
            (t[(a, b)] + t[(b, a)].conj()) * 0.5
        }));
        let a = self.read_off(&tm, lam, w);
        let r1 = self.read_off(&cur.mats, 1.0, w);
        let r0 = self.read_off(&cur.mats, 0.0, w);
        let e: Vec<c64> = a
            .iter()
            .zip(r1.iter().zip(&r0))
            .map(|(a, (x, y))| a - (x - y))
            .collect();
        let rhs: Vec<f64> = self.pmap.iter().map(|pm| pm.pick(&e).re).collect();
        let d = pcg(
            pre,
            &rhs,
            |p| self.hessian_times(cur, lam, w, p),
            TANGENT_PCG_TOL,
            TANGENT_PCG_MAX_ITER,
        )
        .unwrap_or_else(|| {
            let mut d = pre.project_solve(&rhs);
            d.iter_mut().for_each(|x| *x = -*x);
            d
        });
        d.iter().all(|x| x.is_finite()).then_some(d)
    }

    /// Real unknowns of X blocks (one per structure block; 1×1 for a full block) and G
    /// blocks (one per real block when `with_g`).
    pub fn pack(&self, x: &[CMat], g: Option<&[CMat]>) -> Vec<f64> {
        let mut v = vec![0.0; self.m];
        let mut put = |o: usize, mm: &CMat| {
            let r = mm.nrows();
            for k in 0..r {
                v[o + k] = mm[(k, k)].re;
            }
            let mut idx = o + r;
            for k in 0..r {
                for l in k + 1..r {
                    let zz = (mm[(k, l)] + mm[(l, k)].conj()) * 0.5;
                    v[idx] = zz.re;
                    v[idx + 1] = zz.im;
                    idx += 2;
                }
            }
        };
        for (i, xi) in x.iter().enumerate() {
            put(self.x_off[i], xi);
        }
        if let Some(g) = g {
            for (&(_, _, o), gi) in self.g_blocks.iter().zip(g) {
                put(o, gi);
            }
        }
        v
    }

    /// The unknowns of a start at X (and G, in this problem's units): None unless X has the
    /// structure's block shapes and the point is finite and satisfies the local constraints.
    pub(crate) fn start_at(&self, x: &[CMat], g: Option<&[CMat]>) -> Option<Vec<f64>> {
        (Scalings { blocks: x.to_vec() }).check(self.s).ok()?;
        let v = self.pack(x, g);
        (v.iter().all(|x| x.is_finite()) && self.locals_ok(&v)).then_some(v)
    }

    /// X blocks and G blocks of v.
    pub fn unpack(&self, v: &[f64]) -> (Vec<CMat>, Vec<CMat>) {
        let z = self.elementary(v);
        let get = |o: usize, r: usize| CMat::from_fn(r, r, |a, b| z[o + a * r + b]);
        let x = (0..self.s.len())
            .map(|i| get(self.x_off[i], block_dim(self.s, i)))
            .collect();
        let g = self.g_blocks.iter().map(|&(_, r, o)| get(o, r)).collect();
        (x, g)
    }

    fn normalize(&self, v: &mut [f64]) {
        let t: f64 = self.norm_a.iter().zip(v.iter()).map(|(a, b)| a * b).sum();
        let c = self.q.ncols() as f64 / t;
        if c.is_finite() && c > 0.0 {
            v.iter_mut().for_each(|x| *x *= c);
        }
    }

    /// Whether the local constraints hold at v.
    pub(crate) fn locals_ok(&self, v: &[f64]) -> bool {
        let z = self.elementary(v);
        self.locals
            .iter()
            .all(|l| chol(self.local_matrix(l, &z)).is_some())
    }

    /// v + t (v − v_prev) for the largest t ∈ {1, 2, 4, …, 2^(EXTRAPOLATION_DOUBLINGS−1)}
    /// up to which λ_max keeps falling below `l_v` = λ_max(v) (the local constraints
    /// holding), with its λ_max; None if already t = 1 does not improve.
    fn extrapolate(
        &self,
        v: &[f64],
        v_prev: &[f64],
        l_v: f64,
    ) -> Result<Option<(Vec<f64>, f64)>, MuError> {
        let mut found: Option<(Vec<f64>, f64)> = None;
        let mut t = 1.0;
        for _ in 0..EXTRAPOLATION_DOUBLINGS {
            let vt = ahead(v, v_prev, t);
            if !self.locals_ok(&vt) {
                break;
            }
            let lt = self.lambda_max(&vt)?;
            // (a NaN λ_max stops the search too)
            let below = lt < found.as_ref().map_or(l_v, |f| f.1);
            if !below {
                break;
            }
            found = Some((vt, lt));
            t *= 2.0;
        }
        Ok(found)
    }

    /// The level nearest `target` towards `top` at which v is strictly feasible in floating
    /// point, None if not even `top`. Near round-off λ_max(v) < λ does not ensure that
    /// λ X_R − A(v) factors as positive definite, and a centering could not start there.
    fn level_holding(&self, v: &[f64], target: f64, top: f64, w: f64) -> Option<f64> {
        let mut lam = target;
        for _ in 0..LEVEL_HALVINGS {
            if self.barrier(v, lam, w).is_finite() {
                return Some(lam);
            }
            lam = 0.5 * (lam + top);
        }
        self.barrier(v, top, w).is_finite().then_some(top)
    }

    /// The model-based next level and its predicted center (module doc), from the center
    /// v at (level, λ_max) `at` with the path's ρ, its tangent dv/dλ and the previous
    /// center (vp at level lp) for the secant; None where the model does not apply (ρ
    /// outside (0, 0.95), a target not below `lam_next`, or no strictly feasible
    /// prediction after raising the target twice by a factor 3 in distance).
    #[allow(clippy::too_many_arguments)]
    fn path_model_step(
        &self,
        v: &[f64],
        at: (f64, f64),
        rho: f64,
        secant: Option<(&[f64], f64)>,
        lam_next: f64,
        st: &CentersSettings,
        w: f64,
        tangent: Option<&[f64]>,
    ) -> Option<(Vec<f64>, f64)> {
        let (lam, lm) = at;
        if st.path_factor == 0.0 || !(rho > 0.0 && rho < PATH_RHO_MAX) {
            return None;
        }
        let l_star = (lm - rho * lam) / (1.0 - rho);
        if !l_star.is_finite() {
            return None;
        }
        let mut target = l_star + st.path_factor * (lam - l_star);
        for _ in 0..3 {
            if target >= lam_next {
                return None;
            }
            // the tangent's and the secant's predictions of the center at the target; the
            // better centred (lower barrier) of those strictly feasible there
            let along_tangent = tangent.map(|dv| {
                v.iter()
                    .zip(dv)
                    .map(|(a, b)| a + (target - lam) * b)
                    .collect()
            });
            let along_secant = secant.map(|(vp, lp)| ahead(v, vp, (target - lam) / (lam - lp)));
            let best = [along_tangent, along_secant]
                .into_iter()
                .flatten()
                .map(|vt: Vec<f64>| (self.barrier(&vt, target, w), vt))
                .filter(|(phi, _)| phi.is_finite())
                .min_by(|a, b| a.0.total_cmp(&b.0));
            if let Some((_, vt)) = best {
                return Some((vt, target));
            }
            target = l_star + 3.0 * (target - l_star);
        }
        None
    }

    /// The method of centers from v0 (must satisfy the local constraints; G is shrunk
    /// otherwise), with the first level `start_gap` (relative) above λ_max(v0).
    pub fn solve(
        &self,
        v0: Vec<f64>,
        st: &CentersSettings,
        start_gap: f64,
        stop_below: f64,
    ) -> Result<Solution, MuError> {
        let mut v = v0;
        self.normalize(&mut v);
        // shrink G until |G̃| ≤ γ holds strictly
        let gidx: Vec<usize> = self
            .g_blocks
            .iter()
            .flat_map(|&(_, r, o)| o..o + r * r)
            .collect();
        let mut tries = 0;
        while !self.locals_ok(&v) {
            tries += 1;
            if tries > 60 {
                return Err(MuError::NoConvergence {
                    what: "centers start",
                    size: self.m,
                });
            }
            for &i in &gidx {
                v[i] *= 0.5;
            }
            if tries > 50 {
                gidx.iter().for_each(|&i| v[i] = 0.0);
            }
        }
        let mut lm = self.lambda_max(&v)?;
        if !lm.is_finite() {
            return Err(MuError::NoConvergence {
                what: "centers start",
                size: self.m,
            });
        }
        let mut best = (v.clone(), lm);
        let nu_local: f64 = self.locals.iter().map(|l| l.dim as f64).sum();
        let w = st.weight * nu_local.max(1.0) / self.q.ncols().max(1) as f64;
        let mut lam = lm + start_gap * lm.abs().max(1e-12);
        let mut newton = 0;
        let mut status = SolveStatus::IterationLimit;
        let m = self.m;
        let mut prev: Option<(Vec<f64>, f64)> = None;
        // the last finished center with its level and λ_max, for the path model
        let mut last_center: Option<(Vec<f64>, f64, f64)> = None;
        let mut work = NewtonWork::new();
        let mut path_point = None;
        let mut converged_center = None;
        let use_pcg = (m as f64).powi(3) >= PCG_MIN_RATIO * (self.q.ncols() as f64).powi(3);
        // the level at which H was last factored (see the module doc): convergence is
        // claimed only at that level, else the centering goes on from an exact Newton step
        let mut factored_at = f64::NAN;
        let mut force_exact = false;
        'outer: for _ in 0..st.max_outer {
            // a centering that cannot take a Newton step leaves v where it is; the level
            // update would then pinch λ onto λ_max(v) and fake convergence
            let mut centering_failed = false;
            // whether the centering ended at a center (small decrement, or no descent left
            // in round-off) rather than at the step limit: only at a center does a small
            // gap λ_k − λ_max(v_k) say that λ_max(v_k) is near the optimum
            let mut centered = false;
            let mut last_cur = None;
            for _ in 0..st.max_newton_per_center {
                if newton >= st.max_newton {
                    break 'outer;
                }
                newton += 1;
                let Some((g, phi0, cur)) = self.gradient(&v, lam, w) else {
                    centering_failed = true;
                    break;
                };
                // the step by conjugate gradients preconditioned with the last factored
                // Hessian (H d costs O(n³ + m), assembling and factoring H O(m²) and
                // O(m³)); refactored when they do not converge quickly
                let pre = work.precond.as_ref().filter(|_| use_pcg && !force_exact);
                force_exact = false;
                let inexact = pre.and_then(|pre| {
                    pcg(
                        pre,
                        &g,
                        |p| self.hessian_times(&cur, lam, w, p),
                        PCG_TOL,
                        PCG_MAX_ITER,
                    )
                });
                let d = match inexact {
                    Some(d) => d,
                    None => {
                        self.hessian(&cur, lam, w, &mut work);
                        let storage = work.factor_storage();
                        let Some(chol) =
                            ScaledCholesky::new(&work.h, m, storage, &mut work.ridge_at)
                        else {
                            centering_failed = true;
                            break;
                        };
                        let pre = Precond::new(chol, &self.norm_a);
                        let mut d = pre.project_solve(&g);
                        d.iter_mut().for_each(|x| *x = -*x);
                        work.precond = Some(pre);
                        factored_at = lam;
                        d
                    }
                };
                let dec2: f64 = -g.iter().zip(&d).map(|(a, b)| a * b).sum::<f64>();
                if !(dec2.is_finite()) {
                    break;
                }
                if dec2 <= st.newton_tol {
                    centered = true;
                    last_cur = Some(cur);
                    break;
                }
                let mut t = 1.0;
                let mut moved = false;
                for _ in 0..40 {
                    let vt: Vec<f64> = v.iter().zip(&d).map(|(a, b)| a + t * b).collect();
                    let phi = self.barrier(&vt, lam, w);
                    if phi <= phi0 - 0.25 * t * dec2 {
                        v = vt;
                        moved = true;
                        break;
                    }
                    t *= 0.5;
                }
                if !moved {
                    centered = true;
                    last_cur = Some(cur);
                    break;
                }
            }
            self.normalize(&mut v);
            let l_new = self.lambda_max(&v)?;
            if l_new < best.1 {
                best = (v.clone(), l_new);
            }
            if l_new < stop_below {
                status = SolveStatus::Converged;
                break;
            }
            if centering_failed {
                status = SolveStatus::Stalled;
                break;
            }
            let gap = lam - l_new;
            if centered && path_point.is_none() && gap > 0.0 && gap <= st.center_gap * l_new {
                path_point = Some((v.clone(), gap / l_new));
            }
            if centered && gap <= st.rel_tol * l_new.abs().max(1e-300) {
                if factored_at == lam {
                    status = SolveStatus::Converged;
                    if gap > 0.0 {
                        converged_center = Some((v.clone(), gap / l_new, l_new));
                    }
                    break;
                }
                force_exact = true;
                continue;
            }
            if gap.is_nan() || gap <= 0.0 {
                // the centering left the level set (round-off): restart just above
                lam = best.1 + st.rel_tol * best.1.abs();
                v = best.0.clone();
                status = SolveStatus::Stalled;
                if lam <= best.1 {
                    break;
                }
                continue;
            }
            lm = l_new;
            let mut lam_next = lm + st.theta * gap;
            let before = last_center.take();
            if centered {
                last_center = Some((v.clone(), lam, lm));
                let tan = last_cur
                    .as_ref()
                    .zip(work.precond.as_ref())
                    .filter(|_| st.path_factor > 0.0)
                    .and_then(|(c, pre)| self.tangent(&v, c, lam, w, pre));
                let rho = match &before {
                    Some((_, lp, lmp)) => Some((lmp - lm) / (lp - lam)),
                    None => tan.as_ref().map(|_| FIRST_RHO),
                };
                let secant = before.as_ref().map(|(vp, lp, _)| (vp.as_slice(), *lp));
                if let Some((vt, l)) = rho.and_then(|rho| {
                    self.path_model_step(
                        &v,
                        (lam, lm),
                        rho,
                        secant,
                        lam_next,
                        st,
                        w,
                        tan.as_deref(),
                    )
                }) {
                    prev = Some((v, lam));
                    v = vt;
                    lam = l;
                    continue;
                }
            }
            // extrapolation along the last move between centers, doubling the step while
            // λ_max keeps falling: where the optimum is approached only far away (G̃ of a
            // real block growing without bound) the centers creep along a straight valley,
            // about one gap per level, and this jumps ahead (then the secant predictor is
            // skipped: v is already ahead of the next center)
            if let Some((vp, _)) = prev.as_ref() {
                if let Some((mut vt, lt)) = self.extrapolate(&v, vp, lm)? {
                    self.normalize(&mut vt);
                    if lt < best.1 {
                        best = (vt.clone(), lt);
                    }
                    if let Some(l) = self.level_holding(&vt, lt + st.theta * gap, lt + gap, w) {
                        prev = Some((v, lam));
                        v = vt;
                        lm = lt;
                        lam = l;
                        continue;
                    }
                }
            }
            // secant predictor of the next center along λ ↦ v_c(λ), halved until it is
            // strictly feasible at the new level (else the current point)
            if let Some((vp, lp)) = prev.take() {
                let r = (lam_next - lam) / (lam - lp);
                let mut r = if r.is_finite() {
                    r.clamp(0.0, 4.0)
                } else {
                    0.0
                };
                for _ in 0..4 {
                    let vt = ahead(&v, &vp, r);
                    if self.barrier(&vt, lam_next, w).is_finite() {
                        prev = Some((v.clone(), lam));
                        v = vt;
                        break;
                    }
                    r *= 0.5;
                }
            }
            if prev.is_none() {
                prev = Some((v.clone(), lam));
                // v itself stays, and must hold at the new level (not even at the old one
                // means that round-off allows no further progress)
                match self.level_holding(&v, lam_next, lam, w) {
                    Some(l) if l < lam => lam_next = l,
                    _ => {
                        status = SolveStatus::Stalled;
                        break;
                    }
                }
            }
            lam = lam_next;
        }
        let _ = lm;
        Ok(Solution {
            v: best.0,
            newton,
            status,
            path_point,
            last_center: converged_center,
        })
    }
}

/// V T U for U ∈ {I, Qᴴ}, V ∈ {I, Q} of a Hermitian T: [T, T Qᴴ, Q T, Q T Qᴴ].
struct Products([CMat; 4]);

impl Products {
    fn at(&self, v: bool, u: bool) -> &CMat {
        &self.0[(v as usize) * 2 + u as usize]
    }
}

/// What the barrier's second derivatives at a point need from its first: the products of
/// W = S⁻¹, and C_i⁻¹ of every local constraint.
struct Curvature {
    mats: Products,
    local_inv: Vec<CMat>,
}

/// What [`Gevp::solve`] found.
pub(crate) struct Solution {
    /// The best v (lowest λ_max).
    pub v: Vec<f64>,
    /// Newton steps taken.
    pub newton: usize,
    pub status: SolveStatus,
    /// The first center with relative gap ≤ `center_gap`, and that gap (see
    /// [`CentralPoint`]).
    pub path_point: Option<(Vec<f64>, f64)>,
    /// The center where convergence was claimed, its relative gap and λ_max (see
    /// [`CentralPoint::last`]).
    pub last_center: Option<(Vec<f64>, f64, f64)>,
}

impl Solution {
    /// The central point to keep for the next warm start, with the last center as its
    /// `last` (see [`CentralPoint`]): the path point, or, if the search started from the
    /// `last` of `from_last`, that point itself (the search then kept no central point at
    /// the usual gap). `point` gives X (and G) of v in the caller's units, in which λ_max
    /// is `lambda_unit` times the search's.
    pub fn kept_center(
        &self,
        from_last: Option<&CentralPoint>,
        lambda_unit: f64,
        point: impl Fn(&[f64]) -> (Vec<CMat>, Option<Vec<CMat>>),
    ) -> Option<CentralPoint> {
        let at = |v: &[f64], gap: f64, lambda_max: Option<f64>, last| {
            let (x, g) = point(v);
            CentralPoint {
                x,
                g,
                gap,
                lambda_max,
                last,
            }
        };
        let last = self
            .last_center
            .as_ref()
            .map(|(v, gap, l)| Box::new(at(v, *gap, Some(l * lambda_unit), None)));
        match from_last {
            Some(c) => Some(CentralPoint {
                x: c.x.clone(),
                g: c.g.clone(),
                gap: c.gap,
                lambda_max: c.lambda_max,
                last,
            }),
            None => self
                .path_point
                .as_ref()
                .map(|(v, gap)| at(v, *gap, None, last)),
        }
    }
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

impl CentralPoint {
    /// The first level's relative gap from this point, a `last` one, when its λ_max is
    /// now `l_now` (β², on Q; see the type's doc).
    pub(crate) fn last_gap(&self, l_now: f64, st: &CentersSettings) -> Option<f64> {
        let l_then = self.lambda_max.filter(|l| *l > 0.0 && l.is_finite())?;
        let moved = WARM_GAP_FACTOR * (l_now / l_then - 1.0).abs();
        // centering from it lowers λ_max a little: half the tolerance leaves room for that
        let gap = self.gap.min(0.5 * st.rel_tol).max(moved);
        (gap.is_finite() && gap < st.warm_start_gap).then_some(gap)
    }
}

fn logdet(l: &CMat) -> f64 {
    (0..l.nrows()).map(|k| 2.0 * l[(k, k)].re.ln()).sum()
}

/// Lower Cholesky factor (sequential), None unless positive definite.
fn chol(mut a: CMat) -> Option<CMat> {
    let n = a.nrows();
    let par = Par::Seq;
    let mut mem = MemBuffer::new(
        faer::linalg::cholesky::llt::factor::cholesky_in_place_scratch::<c64>(
            n,
            par,
            Default::default(),
        ),
    );
    faer::linalg::cholesky::llt::factor::cholesky_in_place(
        a.as_mut(),
        Default::default(),
        par,
        MemStack::new(&mut mem),
        Default::default(),
    )
    .ok()?;
    for j in 0..n {
        if !(a[(j, j)].re > 0.0 && a[(j, j)].re.is_finite()) {
            return None;
        }
        for i in 0..j {
            a[(i, j)] = Z;
        }
    }
    Some(a)
}

/// rhs ← (L Lᴴ)⁻¹ rhs.
fn chol_solve(l: &CMat, rhs: &mut CMat) {
    let mut mem = MemBuffer::new(faer::dyn_stack::StackReq::EMPTY);
    faer::linalg::cholesky::llt::solve::solve_in_place(
        l.as_ref(),
        rhs.as_mut(),
        Par::Seq,
        MemStack::new(&mut mem),
    );
}

/// rhs ← L⁻¹ rhs.
fn chol_lower_solve(l: &CMat, rhs: &mut CMat) {
    faer::linalg::triangular_solve::solve_lower_triangular_in_place(
        l.as_ref(),
        rhs.as_mut(),
        Par::Seq,
    );
}

/// v + t (v − v_prev): t steps ahead of v_prev → v along the path.
fn ahead(v: &[f64], v_prev: &[f64], t: f64) -> Vec<f64> {
    v.iter().zip(v_prev).map(|(a, b)| a + t * (a - b)).collect()
}

/// The path model is used only while its ρ is below this: near 1 the levels would barely
/// move and its λ* estimate is ill-conditioned.
const PATH_RHO_MAX: f64 = 0.95;

/// The path model's ρ at the first center, before two centers give an estimate (the
/// tangent is then the only predictor). An underestimate only puts the first target
/// higher (measured in docs/performance.md).
const FIRST_RHO: f64 = 0.6;

/// The tangent's conjugate gradients (see [`Gevp::tangent`]): relative residual and
/// iteration limit, then the stale factor's solve alone.
const TANGENT_PCG_TOL: f64 = 0.01;
/// See [`TANGENT_PCG_TOL`].
const TANGENT_PCG_MAX_ITER: usize = 20;

/// Halvings of the distance to the top in [`Gevp::level_holding`].
const LEVEL_HALVINGS: usize = 8;

/// Doublings of the extrapolation step between centers (steps 1, 2, …, 64).
const EXTRAPOLATION_DOUBLINGS: usize = 7;

/// The ridges tried, in order, on the unit-diagonal scaled Hessian.
const RIDGES: [f64; 6] = [0.0, 1e-14, 1e-12, 1e-10, 1e-8, 1e-6];

/// The Newton system's Hessian, factored as H = S L Lᵀ S with S = diag(H)^{-1/2} (Jacobi
/// scaling: the D and G unknowns span many orders of magnitude, and an unscaled Cholesky
/// fails on round-off long before H stops being positive definite) and, if even the scaled
/// matrix is not numerically positive definite, the smallest of [`RIDGES`] that makes it
/// so, searched from just below the last one that worked: the step stays a descent
/// direction.
struct ScaledCholesky {
    l: Mat<f64>,
    scale: Vec<f64>,
}

/// Where in RIDGES a factorization starts. Consecutive Hessians are alike, so it starts at
/// the last ridge that worked, and one below it only every [`RIDGE_RETRY_EVERY`]-th time:
/// starting one below every time failed on ~40 % of the factorizations of analyze's
/// D–G solves, each a whole wasted Cholesky.
#[derive(Default)]
struct RidgeAt {
    last: usize,
    since_lower: usize,
}

/// See [`RidgeAt`].
const RIDGE_RETRY_EVERY: usize = 4;

impl RidgeAt {
    fn first(&mut self) -> usize {
        self.since_lower += 1;
        if self.since_lower >= RIDGE_RETRY_EVERY {
            self.since_lower = 0;
            self.last.saturating_sub(1)
        } else {
            self.last
        }
    }
    fn worked(&mut self, k: usize) {
        self.last = k;
    }
}

/// The Newton step's large buffers, kept across steps: allocating them afresh (m² complex
/// entries, 1.9 MB at m = 346) cost page faults and zeroing on every step. Their storage
/// (not their contents: each solve starts from nothing, so results do not depend on
/// which thread ran what before) also outlives the solve, in [`SPARE_BUFFERS`].
struct NewtonWork {
    hh: Vec<c64>,
    h: Vec<f64>,
    /// The last factored Hessian, the preconditioner of the next steps.
    precond: Option<Precond>,
    /// Storage for the first factorization while there is no `precond` to reuse.
    spare_l: Mat<f64>,
    /// Where the next factorization starts in RIDGES (see [`RidgeAt`]).
    ridge_at: RidgeAt,
}

/// The storage of [`NewtonWork`]'s buffers (hh, h, the Cholesky factor), per thread:
/// a sweep runs two searches per frequency, and megabytes taken afresh for each come from
/// the system (page faults and zeroing) every time.
type Buffers = (Vec<c64>, Vec<f64>, Mat<f64>);

thread_local! {
    /// See [`Buffers`].
    static SPARE_BUFFERS: std::cell::Cell<Option<Buffers>> = const { std::cell::Cell::new(None) };
}

impl NewtonWork {
    fn new() -> Self {
        let (hh, h, spare_l) = SPARE_BUFFERS
            .take()
            .unwrap_or_else(|| (Vec::new(), Vec::new(), Mat::new()));
        Self {
            hh,
            h,
            precond: None,
            spare_l,
            ridge_at: RidgeAt::default(),
        }
    }

    /// The storage for the next factorization: the last factor's, else the spare.
    fn factor_storage(&mut self) -> Mat<f64> {
        self.precond.take().map_or_else(
            || std::mem::replace(&mut self.spare_l, Mat::new()),
            |p| p.chol.l,
        )
    }
}

impl Drop for NewtonWork {
    fn drop(&mut self) {
        let l = self.factor_storage();
        SPARE_BUFFERS.set(Some((
            std::mem::take(&mut self.hh),
            std::mem::take(&mut self.h),
            l,
        )));
    }
}

impl ScaledCholesky {
    /// Factors the m×m row-major symmetric `h`, of which only the upper triangle is read,
    /// into `l` (reused storage; faer's factorization reads the lower triangle).
    fn new(h: &[f64], m: usize, mut l: Mat<f64>, at: &mut RidgeAt) -> Option<Self> {
        let scale: Vec<f64> = (0..m)
            .map(|i| {
                let d = h[i * m + i];
                if d > 0.0 && d.is_finite() {
                    Some(1.0 / d.sqrt())
                } else {
                    None
                }
            })
            .collect::<Option<_>>()?;
        let par = Par::Seq;
        let mut mem = MemBuffer::new(
            faer::linalg::cholesky::llt::factor::cholesky_in_place_scratch::<f64>(
                m,
                par,
                Default::default(),
            ),
        );
        let first = at.first();
        for (k, &ridge) in RIDGES.iter().enumerate().skip(first) {
            l.resize_with(m, m, |_, _| 0.0);
            // column j of the lower triangle is row j of h's upper triangle
            for j in 0..m {
                for i in j..m {
                    l[(i, j)] = h[j * m + i] * scale[i] * scale[j];
                }
                l[(j, j)] += ridge;
            }
            if faer::linalg::cholesky::llt::factor::cholesky_in_place(
                l.as_mut(),
                Default::default(),
                par,
                MemStack::new(&mut mem),
                Default::default(),
            )
            .is_ok()
            {
                at.worked(k);
                return Some(Self { l, scale });
            }
        }
        None
    }

    /// x ← H⁻¹ x.
    fn solve(&self, x: &mut [f64]) {
        x.iter_mut().zip(&self.scale).for_each(|(x, s)| *x *= s);
        substitute(&self.l, x);
        x.iter_mut().zip(&self.scale).for_each(|(x, s)| *x *= s);
    }
}

kernels::widest_simd! {
    /// x ← (L Lᵀ)⁻¹ x for the lower-triangular `l`. These substitutions were a fifth of a
    /// D–G sweep's profile in SSE2; with AVX-512 the sweep's stretches ran 4–12 % faster.
    fn substitute(l: &Mat<f64>, x: &mut [f64]) => substitute_portable
}

/// Forward and back substitution on L's contiguous columns.
#[inline(always)]
fn substitute_portable(l: &Mat<f64>, x: &mut [f64]) {
    let m = x.len();
    let col = |j: usize| &l.col(j).try_as_col_major().unwrap().as_slice()[j..];
    // L y = x
    for j in 0..m {
        let c = col(j);
        let yj = x[j] / c[0];
        x[j] = yj;
        x[j + 1..]
            .iter_mut()
            .zip(&c[1..])
            .for_each(|(x, l)| *x -= yj * l);
    }
    // Lᵀ x = y
    for j in (0..m).rev() {
        let c = col(j);
        let t = dot_wide(&x[j + 1..], &c[1..]);
        x[j] = (x[j] - t) / c[0];
    }
}

/// A factored Hessian H with H⁻¹a (a the normalisation's coefficients).
struct Precond {
    chol: ScaledCholesky,
    ha: Vec<f64>,
    aha: f64,
}

impl Precond {
    fn new(chol: ScaledCholesky, a: &[f64]) -> Self {
        let mut ha = a.to_vec();
        chol.solve(&mut ha);
        let aha = dot(a, &ha);
        Self { chol, ha, aha }
    }

    /// H⁻¹r projected onto aᵀx = 0 in H's metric: H⁻¹r − H⁻¹a (aᵀH⁻¹r)/(aᵀH⁻¹a). With r
    /// the gradient, its negative is the Newton step on aᵀd = 0.
    fn project_solve(&self, r: &[f64]) -> Vec<f64> {
        let mut x = r.to_vec();
        self.chol.solve(&mut x);
        // aᵀH⁻¹r = (H⁻¹a)ᵀr
        let c = dot(&self.ha, r) / self.aha;
        x.iter_mut().zip(&self.ha).for_each(|(x, h)| *x -= c * h);
        x
    }
}

/// aᵀb with eight partial sums (so that it vectorises).
#[inline(always)]
fn dot_wide(a: &[f64], b: &[f64]) -> f64 {
    let mut acc = [0.0; 8];
    let (ca, cb) = (a.chunks_exact(8), b.chunks_exact(8));
    let tail = dot(ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for k in 0..8 {
            acc[k] += x[k] * y[k];
        }
    }
    acc.iter().sum::<f64>() + tail
}

/// Conjugate gradients only where m³ ≥ this × n³ (m unknowns, Q n×n): a Hessian-vector
/// product costs about six n×n products, ~24 n³ flops, and a CG step takes 1–2 of them plus
/// the preconditioner's substitutions, against ~m³/3 + 16 m² for assembling and factoring
/// H; with one unknown per block (m ≈ n to 2n) CG is slower (docs/performance.md).
pub const PCG_MIN_RATIO: f64 = 200.0;

/// Conjugate-gradient iterations per Newton step before the Hessian is refactored: with
/// [`PCG_TOL`], fewer Hessian-vector products for a few more Newton steps, the fastest pair
/// timed (docs/performance.md).
pub const PCG_MAX_ITER: usize = 4;
/// The step is accepted when the preconditioned residual has fallen by this factor.
pub const PCG_TOL: f64 = 0.5;

/// The minimiser of ½dᵀHd + gᵀd on aᵀd = 0 by projected conjugate gradients (Gould, Hribar
/// & Nocedal 2001) with `pre` as preconditioner and H applied by `hv`; None unless the
/// preconditioned residual falls by `tol` within `max_iter` iterations (or if H shows a
/// direction of non-positive curvature). With pre = H it is the exact step in one iteration.
/// `tol` must stay well above √ε: iterated on past round-off, the iterates drift off
/// aᵀd = 0 (seen at tol = 1e-10 in this module's tests).
fn pcg(
    pre: &Precond,
    g: &[f64],
    hv: impl Fn(&[f64]) -> Vec<f64>,
    tol: f64,
    max_iter: usize,
) -> Option<Vec<f64>> {
    let mut r = g.to_vec();
    let mut z = pre.project_solve(&r);
    let mut rz = dot(&r, &z);
    let rz0 = rz;
    if !(rz0 > 0.0 && rz0.is_finite()) {
        return None;
    }
    let mut p: Vec<f64> = z.iter().map(|x| -x).collect();
    let mut d = vec![0.0; g.len()];
    for _ in 0..max_iter {
        let hp = hv(&p);
        let php = dot(&p, &hp);
        if !(php > 0.0 && php.is_finite()) {
            return None;
        }
        let alpha = rz / php;
        d.iter_mut().zip(&p).for_each(|(d, p)| *d += alpha * p);
        r.iter_mut().zip(&hp).for_each(|(r, h)| *r += alpha * h);
        z = pre.project_solve(&r);
        let rz_new = dot(&r, &z);
        if rz_new <= tol * tol * rz0 {
            return Some(d);
        }
        let beta = rz_new / rz;
        p.iter_mut().zip(&z).for_each(|(p, z)| *p = -z + beta * *p);
        rz = rz_new;
    }
    None
}

/// An upper-triangular R with RᴴR = X (X Hermitian positive definite), or None.
pub(crate) fn factor_of_gram(x: &CMat) -> Option<CMat> {
    let n = x.nrows();
    let h = CMat::from_fn(n, n, |a, b| (x[(a, b)] + x[(b, a)].conj()) * 0.5);
    let l = chol(h)?;
    Some(CMat::from_fn(n, n, |i, j| {
        if i <= j {
            l[(j, i)].conj()
        } else {
            Z
        }
    }))
}

#[cfg(test)]
mod tests {
    //! The conjugate-gradient Newton steps against independent routes: H d against the
    //! assembled Hessian and against central differences of the gradient, and the projected
    //! CG against the direct solve with the factored H.
    use super::*;
    use crate::mu::structure::Block;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn rand_mat(rng: &mut ChaCha8Rng, r: usize, c: usize) -> CMat {
        CMat::from_fn(r, c, |_, _| {
            c64::new(rng.gen::<f64>() * 2.0 - 1.0, rng.gen::<f64>() * 2.0 - 1.0)
        })
    }

    /// A mixed structure (repeated real, real, repeated complex, full) with Q 7×7, a point
    /// v with X = I and a small G, and a level 1.5 λ_max(v) above it.
    fn case(rng: &mut ChaCha8Rng) -> (CMat, BlockStructure) {
        let s = BlockStructure::new(vec![
            Block::RealScalar { repeat: 3 },
            Block::RealScalar { repeat: 1 },
            Block::ComplexScalar { repeat: 2 },
            Block::FullComplex { rows: 1, cols: 1 },
        ])
        .unwrap();
        (rand_mat(rng, 7, 7), s)
    }

    fn point(gevp: &Gevp<'_>, s: &BlockStructure, rng: &mut ChaCha8Rng) -> (Vec<f64>, f64) {
        let x: Vec<CMat> = (0..s.len())
            .map(|i| {
                let r = block_dim(s, i);
                CMat::from_fn(r, r, |a, b| if a == b { c64::new(1.0, 0.0) } else { Z })
            })
            .collect();
        let g: Vec<CMat> = gevp
            .g_blocks
            .iter()
            .map(|&(_, r, _)| {
                let m = rand_mat(rng, r, r) * faer::Scale(c64::new(0.05, 0.0));
                CMat::from_fn(r, r, |a, b| (m[(a, b)] + m[(b, a)].conj()) * 0.5)
            })
            .collect();
        let v = gevp.pack(&x, Some(&g));
        let lam = 1.5 * gevp.lambda_max(&v).unwrap();
        (v, lam)
    }

    fn full_hessian(h: &[f64], m: usize) -> Vec<f64> {
        let mut f = vec![0.0; m * m];
        for p in 0..m {
            for q in p..m {
                f[p * m + q] = h[p * m + q];
                f[q * m + p] = h[p * m + q];
            }
        }
        f
    }

    #[test]
    fn hessian_times_matches_the_assembled_hessian_and_the_gradient() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let (q, s) = case(&mut rng);
        let gevp = Gevp::new(q.as_ref(), &s, true, 10.0);
        let (v, lam) = point(&gevp, &s, &mut rng);
        let (m, w) = (gevp.m, 2.0);
        let (_, _, cur) = gevp.gradient(&v, lam, w).unwrap();
        let mut work = NewtonWork::new();
        gevp.hessian(&cur, lam, w, &mut work);
        let h = full_hessian(&work.h, m);
        for _ in 0..3 {
            let d: Vec<f64> = (0..m).map(|_| rng.gen::<f64>() - 0.5).collect();
            let hv = gevp.hessian_times(&cur, lam, w, &d);
            let hd: Vec<f64> = (0..m).map(|p| dot(&h[p * m..(p + 1) * m], &d)).collect();
            let scale = hd.iter().fold(0.0f64, |a, x| a.max(x.abs()));
            for (a, b) in hv.iter().zip(&hd) {
                assert!((a - b).abs() <= 1e-11 * scale, "H d {a} against {b}");
            }
            // central differences of the gradient, O(ε²) accurate
            let eps = 1e-5;
            let at = |t: f64| {
                let vt: Vec<f64> = v.iter().zip(&d).map(|(x, y)| x + t * y).collect();
                gevp.gradient(&vt, lam, w).unwrap().0
            };
            let (gp, gm) = (at(eps), at(-eps));
            for (p, a) in hv.iter().enumerate() {
                let fd = (gp[p] - gm[p]) / (2.0 * eps);
                assert!(
                    (a - fd).abs() <= 1e-6 * scale,
                    "H d {a} against differences {fd}"
                );
            }
        }
    }

    #[test]
    fn tangent_solves_the_newton_system_of_the_level_derivative() {
        // H dv = −∂_λ∇Φ on aᵀdv = 0, with ∂_λ∇Φ by central differences of the gradient
        // in λ (the tangent forms it analytically)
        let mut rng = ChaCha8Rng::seed_from_u64(13);
        let (q, s) = case(&mut rng);
        let gevp = Gevp::new(q.as_ref(), &s, true, 10.0);
        let (v, lam) = point(&gevp, &s, &mut rng);
        let (m, w) = (gevp.m, 2.0);
        let (_, _, cur) = gevp.gradient(&v, lam, w).unwrap();
        let mut work = NewtonWork::new();
        gevp.hessian(&cur, lam, w, &mut work);
        let h = full_hessian(&work.h, m);
        let pre = Precond::new(
            ScaledCholesky::new(&work.h, m, Mat::new(), &mut work.ridge_at).unwrap(),
            &gevp.norm_a,
        );
        let d = gevp.tangent(&v, &cur, lam, w, &pre).unwrap();
        let eps = 1e-6 * lam;
        let (gp, gm) = (
            gevp.gradient(&v, lam + eps, w).unwrap().0,
            gevp.gradient(&v, lam - eps, w).unwrap().0,
        );
        let dl: Vec<f64> = gp
            .iter()
            .zip(&gm)
            .map(|(a, b)| (a - b) / (2.0 * eps))
            .collect();
        // r = H d + ∂_λ∇Φ must be a multiple of a (the normalisation's multiplier)
        let mut r: Vec<f64> = (0..m)
            .map(|p| dot(&h[p * m..(p + 1) * m], &d) + dl[p])
            .collect();
        let a = &gevp.norm_a;
        let nu = dot(a, &r) / dot(a, a);
        r.iter_mut().zip(a).for_each(|(r, a)| *r -= nu * a);
        let scale = dl.iter().fold(0.0f64, |acc, x| acc.max(x.abs()));
        let worst = r.iter().fold(0.0f64, |acc, x| acc.max(x.abs()));
        assert!(worst <= 1e-6 * scale, "residual {worst} (scale {scale})");
        let ad = dot(a, &d);
        let dscale = d.iter().fold(0.0f64, |acc, x| acc.max(x.abs()));
        assert!(ad.abs() <= 1e-10 * dscale, "off aᵀd = 0: {ad}");
        assert!(dscale > 0.0, "a zero tangent");
    }

    #[test]
    fn projected_cg_gives_the_newton_step_on_the_normalisation() {
        let mut rng = ChaCha8Rng::seed_from_u64(12);
        let (q, s) = case(&mut rng);
        let gevp = Gevp::new(q.as_ref(), &s, true, 10.0);
        let (v, lam) = point(&gevp, &s, &mut rng);
        let (m, w) = (gevp.m, 2.0);
        let (g, _, cur) = gevp.gradient(&v, lam, w).unwrap();
        let mut work = NewtonWork::new();
        gevp.hessian(&cur, lam, w, &mut work);
        let exact = Precond::new(
            ScaledCholesky::new(&work.h, m, Mat::new(), &mut work.ridge_at).unwrap(),
            &gevp.norm_a,
        );
        let newton: Vec<f64> = exact.project_solve(&g).iter().map(|x| -x).collect();
        let hv = |p: &[f64]| gevp.hessian_times(&cur, lam, w, p);
        let close = |d: &[f64], tol: f64| {
            let scale = newton.iter().fold(0.0f64, |a, x| a.max(x.abs()));
            let ad = dot(&gevp.norm_a, d);
            assert!(
                ad.abs() <= 1e-10 * scale,
                "off aᵀd = 0: {ad} (scale {scale})"
            );
            for (a, b) in d.iter().zip(&newton) {
                assert!((a - b).abs() <= tol * scale, "step {a} against {b}");
            }
        };
        // with the exact Hessian as preconditioner: the Newton step in one iteration
        close(&pcg(&exact, &g, hv, 1e-7, 1).expect("one iteration"), 1e-9);
        // with the Hessian of another point: the same step after more iterations
        let (v2, _) = point(&gevp, &s, &mut rng);
        let (_, _, cur2) = gevp.gradient(&v2, lam, w).unwrap();
        gevp.hessian(&cur2, lam, w, &mut work);
        let stale = Precond::new(
            ScaledCholesky::new(&work.h, m, Mat::new(), &mut work.ridge_at).unwrap(),
            &gevp.norm_a,
        );
        let d = pcg(&stale, &g, hv, 1e-7, m).expect("converges within m iterations");
        close(&d, 1e-6);
        assert!(
            pcg(&stale, &g, hv, 1e-7, 1).is_none(),
            "a stale preconditioner cannot converge to 1e-7 in one iteration"
        );
    }

    #[test]
    fn the_substitutions_for_every_cpu_agree_bit_for_bit_and_solve_l_lt() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        for m in [1, 7, 33, 346] {
            // L with a dominant diagonal, so that L Lᵀ is well conditioned
            let l = Mat::<f64>::from_fn(m, m, |i, j| match i.cmp(&j) {
                std::cmp::Ordering::Less => 0.0,
                std::cmp::Ordering::Equal => 2.0 + rng.gen::<f64>(),
                std::cmp::Ordering::Greater => (rng.gen::<f64>() - 0.5) / (m as f64).sqrt(),
            });
            let b: Vec<f64> = (0..m).map(|_| rng.gen::<f64>() - 0.5).collect();
            let mut x = b.clone();
            substitute(&l, &mut x);
            let mut y = b.clone();
            substitute_portable(&l, &mut y);
            assert_eq!(x, y, "m = {m}: the vectorised and portable versions differ");
            // L Lᵀ x = b
            let lt_x: Vec<f64> = (0..m)
                .map(|i| (i..m).map(|k| l[(k, i)] * x[k]).sum())
                .collect();
            for i in 0..m {
                let r: f64 = (0..=i).map(|k| l[(i, k)] * lt_x[k]).sum::<f64>() - b[i];
                assert!(r.abs() <= 1e-12, "m = {m}: residual {r} in row {i}");
            }
        }
    }
}
