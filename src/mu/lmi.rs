//! Exact μ upper bounds as LMIs, solved by clarabel through [`crate::lmi`].
//!
//! **Optimal D** (real blocks treated as complex). For D in the commutant of Δ with
//! X = DᴴD (X_L on Q's rows, X_R on its columns, see [`super::structure`]),
//!
//! σ̄(D_L Q D_R⁻¹) ≤ β  ⟺  Qᴴ X_L Q ⪯ β² X_R,
//!
//! so inf_D σ̄(D_L Q D_R⁻¹) (seed, after Eq. (8)) is the least β for which some X ≻ 0 in
//! the commutant — a full Hermitian r×r X_i per repeated scalar of size r, x_i·I per full
//! block — satisfies that LMI.
//!
//! **Mixed D–G** (Fan, Tits & Doyle 1991): μ(Q) ≤ β if some X ≻ 0 in the commutant and a
//! Hermitian G, nonzero only on the real blocks (a full Hermitian r×r G_i per repeated
//! real scalar), satisfy
//!
//! Qᴴ X_L Q + j(G Q − Qᴴ G) − β² X_R ⪯ 0.
//!
//! **Margin LMI at fixed β.** With Q̃ = Q/β and G̃ = G/β,
//!
//! maximize s  s.t.  X_R − Q̃ᴴ X_L Q̃ − j(G̃ Q̃ − Q̃ᴴ G̃) ⪰ s I,   X_i ⪰ 0,
//!                   Σ_i tr X_i = N (the number of D entries),
//!                   and for D–G also  X_i ⪰ s I,  −γ I ⪯ G̃_i ⪯ γ I,
//!
//! β is feasible iff s ≥ 0 (s > 0 forces X ≻ 0: for D alone because Q̃ᴴ X_L Q̃ ⪰ 0, for
//! D–G through X_i ⪰ sI). The trace fixes the scale of the homogeneous X, so s ≤ 1 and no
//! bound on the conditioning of X is imposed; γ ([`LmiMuSettings::g_bound`]) keeps G̃
//! bounded where a real block lets G grow without limit (μ = 0 directions).
//! This normalisation replaces the usual `I ⪯ X ⪯ κI`: maximising s there drives X to
//! its κ bound, which left clarabel at reduced accuracy (`AlmostSolved`,
//! `InsufficientProgress`) near the optimum on the AB13MD reference cases.
//!
//! **Search over β.** The bracket starts at a lower value (for D: ρ(Q) when every block is
//! square, σ̄ of full diagonal blocks, ρ of scalar ones; for D–G: 0; both raised by the
//! engine's lower bound when [`LmiMuSettings::lower_start`]) and the best of Osborne,
//! Perron and the warm start. Each margin solve at β either raises the lower end (s < 0)
//! or lowers the feasible end (s ≥ 0). The next β is the regula falsi root of s(β)
//! (Illinois variant) once s is known at both ends, else the secant root of the last two
//! solves, else the midpoint; a root at or above the best certified bound means the
//! optimum is next to it, so the next solve is just below it. Every solve's X (and G) is
//! turned into a certified bound — σ̄(D_L Q D_R⁻¹) for D, and
//! β_c² = max(0, λ_max(D_R⁻ᴴ (Qᴴ X_L Q + j(G Q − Qᴴ G)) D_R⁻¹)) for D–G — and the best
//! is kept. The search stops when the best certified bound is within the tolerance of the
//! lower end, which a solve just below it (s < 0) typically confirms: near the optimum the
//! X of a slightly infeasible β is already a near-optimal D. The returned bound is
//! recomputed from the returned scalings, never the β of
//! a solve, so it is a valid bound for them whatever the solver's accuracy. D_i is the
//! upper Cholesky factor of X_i (the engine's convention for [`Scalings`]; any D_i with
//! D_iᴴD_i = X_i gives the same bound).

#![allow(non_snake_case)]

use std::ops::Range;
use std::time::Instant;

use faer::linalg::solvers::DenseSolveCore;
use faer::{c64, MatRef};

use super::scaling::{GScalings, Scalings};
use super::structure::{Block, BlockStructure};
use super::{lower, osborne, perron, MuError, MuSettings, SolveStatus, UpperBound, WarmStart};
use crate::linalg::kernels;
use crate::linalg::{CMat, Tolerance};
use crate::lmi::{Lmi, LmiProblem, LmiSettings, LmiStatus, SparseHermitian};

/// Settings of the LMI bounds, with documented defaults.
#[derive(Debug, Clone, PartialEq)]
pub struct LmiMuSettings {
    /// The conic solver (defaults of [`LmiSettings`]).
    pub solver: LmiSettings,
    /// Stop when `best − lower ≤ tol.abs·β₀ + tol.rel·best`, β₀ the starting upper bound
    /// (default abs 1e-10, rel 1e-7).
    pub tol: Tolerance,
    /// Margin solves at most (default 40).
    pub max_solves: usize,
    /// Failed solves (status other than `Solved`/`AlmostSolved`; the margin LMI is always
    /// feasible) tolerated before giving up with `Stalled` (default 3).
    pub max_failures: usize,
    /// γ in −γI ⪯ G̃_i ⪯ γI, in the units of the margin LMI (Σ tr X_i = N, Q̃ = Q/β)
    /// (default 1e4). Only a bound that proves μ = 0 needs G̃ to grow without limit.
    pub g_bound: f64,
    /// Raise the starting lower value with the engine's lower bound (default true).
    pub lower_start: bool,
    /// The returned scalings must satisfy λ_max(Qᴴ X_L Q + j(GQ − QᴴG) − β² X_R) ≤
    /// `certificate_tol`·max(cond X, 100)·(‖Qᴴ X_L Q‖ + ‖j(GQ − QᴴG)‖ + β²‖X_R‖) at the
    /// returned β, checked directly in these coordinates (default 1e-14). β itself comes
    /// from the congruence with D_R⁻¹, whose round-off grows with cond X; a larger
    /// residual sets the status to `Stalled`.
    pub certificate_tol: f64,
    /// Settings of the engine's Osborne, Perron and lower bounds used for the bracket.
    pub mu: MuSettings,
}

impl Default for LmiMuSettings {
    fn default() -> Self {
        Self {
            solver: LmiSettings::default(),
            tol: Tolerance::new(1e-10, 1e-7),
            max_solves: 40,
            max_failures: 3,
            g_bound: 1e4,
            lower_start: true,
            certificate_tol: 1e-14,
            mu: MuSettings::default(),
        }
    }
}

impl LmiMuSettings {
    pub fn validate(&self) -> Result<(), MuError> {
        self.solver.validate()?;
        self.mu.validate()?;
        let bad = |field: &'static str, reason: &str| MuError::Settings {
            field,
            reason: reason.to_string(),
        };
        if !(self.tol.rel > 0.0 && self.tol.rel < 1.0 && self.tol.abs >= 0.0) {
            return Err(bad("lmi.tol", "need 0 < rel < 1 and abs ≥ 0"));
        }
        if self.max_solves == 0 {
            return Err(bad("lmi.max_solves", "must be at least 1"));
        }
        if !(self.g_bound.is_finite() && self.g_bound > 0.0) {
            return Err(bad("lmi.g_bound", "must be finite and > 0"));
        }
        if !(self.certificate_tol.is_finite() && self.certificate_tol > 0.0) {
            return Err(bad("lmi.certificate_tol", "must be finite and > 0"));
        }
        Ok(())
    }
}

/// Which LMI bound.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LmiBoundKind {
    /// inf_D σ̄(D_L Q D_R⁻¹), real blocks treated as complex.
    OptimalD,
    /// The D–G bound; equal to `OptimalD` for structures without real blocks.
    MixedDG,
}

/// An LMI bound with everything that proves it.
#[derive(Debug, Clone)]
pub struct LmiBound {
    /// The bound with D (upper-triangular blocks, D_iᴴD_i = X_i, last block's (0, 0)
    /// entry 1) and, for D–G, G; `iterations` counts margin solves.
    pub upper: UpperBound,
    /// X_i = D_iᴴ D_i, one block per structure block (1×1 for a full block).
    pub x: Vec<CMat>,
    /// The largest β judged infeasible (or the starting lower value).
    pub beta_lower: f64,
    /// Margin solves and their interior-point iterations.
    pub solves: usize,
    pub ipm_iterations: usize,
    /// Wall time of all margin solves, seconds.
    pub lmi_time_s: f64,
    /// λ_max(Qᴴ X_L Q + j(GQ − QᴴG) − bound² X_R) over the norm in
    /// [`LmiMuSettings::certificate_tol`], at the returned scalings (≤ 0 up to round-off).
    pub certificate_residual: f64,
    /// cond X = max_i λ_max(X_i) / min_i λ_min(X_i) of the returned scalings.
    pub x_condition: f64,
}

/// The margin LMI at one β, with the variables' layout.
#[derive(Debug, Clone)]
pub struct MarginLmi {
    pub problem: LmiProblem,
    pub beta: f64,
    /// Variables of X_i (r² for a repeated scalar, 1 for a full block).
    pub x_vars: Vec<Range<usize>>,
    /// Variables of G̃_i for real blocks (D–G only), `None` elsewhere.
    pub g_vars: Vec<Option<Range<usize>>>,
    pub s_var: usize,
}

/// The result of one margin solve.
#[derive(Debug, Clone)]
pub struct MarginSolution {
    pub status: LmiStatus,
    /// The margin s (β is feasible iff s ≥ 0).
    pub s: f64,
    /// X_i blocks.
    pub x: Vec<CMat>,
    /// G_i = β·G̃_i blocks of real blocks, in the unscaled LMI (D–G only).
    pub g: Vec<Option<CMat>>,
    pub iterations: u32,
    pub solve_time_s: f64,
}

/// Hermitian r×r basis: r real diagonal units, then for each a < b the pair
/// E_ab + E_ba, j(E_ab − E_ba). Entries `(a, b, value)` of both triangles.
fn hermitian_basis(r: usize) -> Vec<Vec<(usize, usize, c64)>> {
    let one = c64::new(1.0, 0.0);
    let j = c64::new(0.0, 1.0);
    let mut out: Vec<Vec<(usize, usize, c64)>> = (0..r).map(|a| vec![(a, a, one)]).collect();
    for a in 0..r {
        for b in a + 1..r {
            out.push(vec![(a, b, one), (b, a, one)]);
            out.push(vec![(a, b, j), (b, a, -j)]);
        }
    }
    out
}

/// The Hermitian r×r matrix Σ v_k B_k from its r² variables in the order of
/// [`MarginLmi::x_vars`] and [`MarginLmi::g_vars`]: the r diagonal entries, then for each
/// a < b (row by row) the real and the imaginary part of entry (a, b).
pub fn hermitian_block(r: usize, v: &[f64]) -> CMat {
    let mut m = CMat::zeros(r, r);
    for (k, e) in hermitian_basis(r).iter().enumerate() {
        for &(a, b, z) in e {
            m[(a, b)] += z * v[k];
        }
    }
    m
}

/// The entries (global indices) that a basis element of block `i` places in X_L (on Q's
/// rows) or X_R (on Q's columns): the element itself for a scalar block, the identity for
/// a full block.
fn placed(
    s: &BlockStructure,
    i: usize,
    e: &[(usize, usize, c64)],
    left: bool,
) -> Vec<(usize, usize, c64)> {
    let range = if left { s.q_rows(i) } else { s.q_cols(i) };
    if s.blocks()[i].is_scalar() {
        e.iter()
            .map(|&(a, b, z)| (range.start + a, range.start + b, z))
            .collect()
    } else {
        range.map(|k| (k, k, c64::new(1.0, 0.0))).collect()
    }
}

fn lmi_err(e: crate::lmi::LmiError) -> MuError {
    MuError::from(e)
}

/// An r×r Hermitian block LMI on the variables `vars` (basis above): Σ v_k B_k·sign +
/// c·I (+ s_coef·s·I) ⪰ 0, posed as a linear inequality when r = 1.
fn add_block_constraint(
    p: &mut LmiProblem,
    r: usize,
    vars: &Range<usize>,
    sign: f64,
    constant: f64,
    s_coef: Option<(usize, f64)>,
) -> Result<(), MuError> {
    if r == 1 {
        // sign·v + constant + s_coef·s ≥ 0  ⟺  −sign·v − s_coef·s ≤ constant
        let mut a = vec![(vars.start, -sign)];
        if let Some((sv, c)) = s_coef {
            a.push((sv, -c));
        }
        p.add_inequality(&a, constant).map_err(lmi_err)?;
        return Ok(());
    }
    let mut l = Lmi::new(r).map_err(|e| lmi_err(e.into()))?;
    if constant != 0.0 {
        l.add_constant(&SparseHermitian::identity(r).scaled(constant))
            .map_err(lmi_err)?;
    }
    for (k, e) in hermitian_basis(r).iter().enumerate() {
        // the upper triangle only: `from_entries` reads a lower entry as its conjugate
        let upper = e.iter().filter(|t| t.0 <= t.1);
        let m = SparseHermitian::from_entries(r, upper.map(|&(a, b, z)| (a, b, z * sign)))
            .map_err(|e| lmi_err(e.into()))?;
        l.add_term(vars.start + k, &m).map_err(lmi_err)?;
    }
    if let Some((sv, c)) = s_coef {
        l.add_term(sv, &SparseHermitian::identity(r).scaled(c))
            .map_err(lmi_err)?;
    }
    p.add_lmi(l).map_err(lmi_err)?;
    Ok(())
}

/// The margin LMI at β > 0 (see the module doc). `kind` selects D alone or D–G.
pub fn margin_lmi(
    q: MatRef<'_, c64>,
    s: &BlockStructure,
    beta: f64,
    kind: LmiBoundKind,
    settings: &LmiMuSettings,
) -> Result<MarginLmi, MuError> {
    s.validate_q(q)?;
    if !(beta.is_finite() && beta > 0.0) {
        return Err(MuError::Settings {
            field: "beta",
            reason: format!("the margin LMI needs a finite β > 0, got {beta}"),
        });
    }
    let mixed = kind == LmiBoundKind::MixedDG;
    let n = q.ncols();
    let ib = 1.0 / beta;
    let qt = CMat::from_fn(q.nrows(), n, |i, j| q[(i, j)] * ib);
    let mut p = LmiProblem::new();
    let mut x_vars = Vec::new();
    let mut g_vars = Vec::new();
    for (i, b) in s.blocks().iter().enumerate() {
        let r = b.scaling_dim();
        x_vars.push(p.add_variables(&format!("X{i}"), r * r));
        g_vars.push(if mixed && b.is_real() {
            Some(p.add_variables(&format!("G{i}"), r * r))
        } else {
            None
        });
    }
    let s_var = p.add_variable("s");
    p.set_objective_coefficient(s_var, -1.0).map_err(lmi_err)?;

    let mut main = Lmi::new(n).map_err(|e| lmi_err(e.into()))?;
    let mut coef = CMat::zeros(n, n);
    for (i, b) in s.blocks().iter().enumerate() {
        let r = b.scaling_dim();
        for (k, e) in hermitian_basis(r).iter().enumerate() {
            // X_R − Q̃ᴴ X_L Q̃ for this basis element
            coef.fill(c64::new(0.0, 0.0));
            for (a, bb, z) in placed(s, i, e, false) {
                coef[(a, bb)] += z;
            }
            for (ra, rb, z) in placed(s, i, e, true) {
                for l in 0..n {
                    let w = z * qt[(rb, l)];
                    if w == c64::new(0.0, 0.0) {
                        continue;
                    }
                    for kk in 0..n {
                        coef[(kk, l)] -= qt[(ra, kk)].conj() * w;
                    }
                }
            }
            let m = SparseHermitian::from_dense(coef.as_ref()).map_err(|e| lmi_err(e.into()))?;
            main.add_term(x_vars[i].start + k, &m).map_err(lmi_err)?;
        }
        if let Some(gv) = &g_vars[i] {
            let (rows, cols) = (s.q_rows(i), s.q_cols(i));
            for (k, e) in hermitian_basis(r).iter().enumerate() {
                // −j(A − Aᴴ) with A = G̃ Q̃: row cols.start + a of A is Σ_b E_ab Q̃[rows.start + b, :]
                let mut a_mat = CMat::zeros(n, n);
                for &(a, bb, z) in e {
                    for l in 0..n {
                        a_mat[(cols.start + a, l)] += z * qt[(rows.start + bb, l)];
                    }
                }
                let mj = c64::new(0.0, -1.0);
                let m = CMat::from_fn(n, n, |kk, l| mj * (a_mat[(kk, l)] - a_mat[(l, kk)].conj()));
                let m = SparseHermitian::from_dense(m.as_ref()).map_err(|e| lmi_err(e.into()))?;
                main.add_term(gv.start + k, &m).map_err(lmi_err)?;
            }
        }
    }
    main.add_term(s_var, &SparseHermitian::identity(n).scaled(-1.0))
        .map_err(lmi_err)?;
    p.add_lmi(main).map_err(lmi_err)?;

    let mut trace = Vec::new();
    let mut n_d = 0usize;
    for (i, b) in s.blocks().iter().enumerate() {
        let r = b.scaling_dim();
        n_d += r;
        trace.extend((0..r).map(|a| (x_vars[i].start + a, 1.0)));
        add_block_constraint(&mut p, r, &x_vars[i], 1.0, 0.0, None)?;
        if mixed {
            add_block_constraint(&mut p, r, &x_vars[i], 1.0, 0.0, Some((s_var, -1.0)))?;
        }
        if let Some(gv) = &g_vars[i] {
            let gamma = settings.g_bound;
            add_block_constraint(&mut p, r, gv, 1.0, gamma, None)?;
            add_block_constraint(&mut p, r, gv, -1.0, gamma, None)?;
        }
    }
    p.add_equality(&trace, n_d as f64).map_err(lmi_err)?;
    Ok(MarginLmi {
        problem: p,
        beta,
        x_vars,
        g_vars,
        s_var,
    })
}

impl MarginLmi {
    /// Solve the margin LMI.
    pub fn solve(&self, settings: &LmiSettings) -> Result<MarginSolution, MuError> {
        let sol = self.problem.solve(settings).map_err(lmi_err)?;
        let dim = |v: &Range<usize>| (v.len() as f64).sqrt().round() as usize;
        let x = self
            .x_vars
            .iter()
            .map(|v| hermitian_block(dim(v), &sol.x[v.clone()]))
            .collect();
        let g = self
            .g_vars
            .iter()
            .map(|gv| {
                gv.as_ref().map(|v| {
                    let m = hermitian_block(dim(v), &sol.x[v.clone()]);
                    CMat::from_fn(m.nrows(), m.ncols(), |a, b| m[(a, b)] * self.beta)
                })
            })
            .collect();
        Ok(MarginSolution {
            status: sol.status,
            s: sol.x[self.s_var],
            x,
            g,
            iterations: sol.iterations,
            solve_time_s: sol.wall_time_s,
        })
    }
}

/// Upper-triangular R with RᴴR = X (Cholesky), or `None` if X is not positive definite.
fn upper_factor(x: &CMat) -> Option<CMat> {
    let n = x.nrows();
    let llt = x.llt(faer::Side::Lower).ok()?;
    let l = llt.L();
    // the diagonal of a Hermitian Cholesky factor is real; drop round-off in Im
    let r = CMat::from_fn(n, n, |i, j| match i.cmp(&j) {
        std::cmp::Ordering::Less => l[(j, i)].conj(),
        std::cmp::Ordering::Equal => c64::new(l[(i, i)].re, 0.0),
        std::cmp::Ordering::Greater => c64::new(0.0, 0.0),
    });
    (0..n)
        .all(|k| r[(k, k)].re.is_finite() && r[(k, k)].re > 0.0)
        .then_some(r)
}

/// Scalings normalised so the last block's X(0, 0) is 1, with the G blocks scaled alike.
fn normalise(x: &[CMat], g: &[Option<CMat>]) -> Option<(Vec<CMat>, Vec<Option<CMat>>)> {
    let c = x.last()?[(0, 0)].re;
    if !(c.is_finite() && c > 0.0) {
        return None;
    }
    let sc = |m: &CMat| CMat::from_fn(m.nrows(), m.ncols(), |a, b| m[(a, b)] / c);
    Some((
        x.iter().map(sc).collect(),
        g.iter().map(|m| m.as_ref().map(sc)).collect(),
    ))
}

/// X_L (on Q's rows) and X_R (on Q's columns) as dense block-diagonal matrices.
fn x_lr(s: &BlockStructure, x: &[CMat]) -> (CMat, CMat) {
    let (nr, nc) = s.q_shape();
    let mut xl = CMat::zeros(nr, nr);
    let mut xr = CMat::zeros(nc, nc);
    for (i, b) in s.blocks().iter().enumerate() {
        for (m, range) in [(&mut xl, s.q_rows(i)), (&mut xr, s.q_cols(i))] {
            for (a, ra) in range.clone().enumerate() {
                for (bb, rb) in range.clone().enumerate() {
                    m[(ra, rb)] = if b.is_scalar() {
                        x[i][(a, bb)]
                    } else if a == bb {
                        x[i][(0, 0)]
                    } else {
                        c64::new(0.0, 0.0)
                    };
                }
            }
        }
    }
    (xl, xr)
}

/// The G of the LMI as a (Σ rows)×(Σ cols) matrix (zero off the real blocks).
fn g_full(s: &BlockStructure, g: &[Option<CMat>]) -> CMat {
    let gs = GScalings {
        blocks: g.iter().flatten().cloned().collect(),
    };
    gs.embed(s)
}

/// Qᴴ X_L Q + j(G Q − Qᴴ Gᴴ) (G absent: the first term alone).
fn lmi_lhs(q: MatRef<'_, c64>, xl: &CMat, g: Option<&CMat>) -> (CMat, f64) {
    let qxq = q.adjoint() * xl * q;
    let mut scale = frob(&qxq);
    let mut m = qxq;
    if let Some(g) = g {
        let gq = g * q;
        let j = c64::new(0.0, 1.0);
        let t = CMat::from_fn(m.nrows(), m.ncols(), |a, b| {
            j * (gq[(a, b)] - gq[(b, a)].conj())
        });
        scale += frob(&t);
        m += &t;
    }
    (m, scale)
}

fn frob(m: &CMat) -> f64 {
    let mut acc = 0.0;
    for j in 0..m.ncols() {
        for i in 0..m.nrows() {
            acc += m[(i, j)].norm_sqr();
        }
    }
    acc.sqrt()
}

/// A candidate bound certified by its scalings.
#[derive(Clone)]
struct Certified {
    bound: f64,
    x: Vec<CMat>,
    g: Vec<Option<CMat>>,
}

/// The bound that (X, G) proves: σ̄(D_L Q D_R⁻¹) without G, else
/// sqrt(max(0, λ_max(D_R⁻ᴴ (Qᴴ X_L Q + j(GQ − QᴴG)) D_R⁻¹))). `None` if X is not
/// positive definite.
fn certify(
    q: MatRef<'_, c64>,
    s: &BlockStructure,
    x: &[CMat],
    g: &[Option<CMat>],
) -> Result<Option<Certified>, MuError> {
    let Some((x, g)) = normalise(x, g) else {
        return Ok(None);
    };
    let mut rs = Vec::with_capacity(x.len());
    for xi in &x {
        match upper_factor(xi) {
            Some(r) => rs.push(r),
            None => return Ok(None),
        }
    }
    let d = Scalings { blocks: rs };
    let bound = if g.iter().all(Option::is_none) {
        let m = d.apply(q, s)?;
        kernels::sigma_max(m.as_ref())?
    } else {
        let (xl, _) = x_lr(s, &x);
        let gf = g_full(s, &g);
        let (lhs, _) = lmi_lhs(q, &xl, Some(&gf));
        // D_R⁻ᴴ · lhs · D_R⁻¹, D_R block diagonal from the factors (placed like X_R)
        let (_, dr) = x_lr(s, &d.blocks);
        let rinv = dr.partial_piv_lu().inverse();
        let m = rinv.adjoint() * &lhs * &rinv;
        let mh = CMat::from_fn(m.nrows(), m.ncols(), |a, b| {
            (m[(a, b)] + m[(b, a)].conj()) * 0.5
        });
        let (vals, _) = kernels::herm_eig(mh.as_ref())?;
        vals.last().copied().unwrap_or(0.0).max(0.0).sqrt()
    };
    Ok(Some(Certified { bound, x, g }))
}

/// The starting lower value of the optimal-D bound: ρ(Q) when every block is square
/// (then D_L = D_R and ρ(D Q D⁻¹) = ρ(Q) ≤ σ̄), and the diagonal blocks, which D only
/// conjugates: ρ(Q_ii) for scalars, σ̄(Q_ii) for full blocks.
fn d_lower_value(q: MatRef<'_, c64>, s: &BlockStructure) -> Result<f64, MuError> {
    let rho = |m: MatRef<'_, c64>| -> Result<f64, MuError> {
        Ok(kernels::eigvals(m)?
            .iter()
            .map(|z| z.norm())
            .fold(0.0, f64::max))
    };
    let mut lo: f64 = 0.0;
    if s.blocks().iter().all(|b| b.rows() == b.cols()) {
        lo = rho(q)?;
    }
    for (i, b) in s.blocks().iter().enumerate() {
        let (rows, cols) = (s.q_rows(i), s.q_cols(i));
        let qii = q
            .subrows(rows.start, rows.len())
            .subcols(cols.start, cols.len());
        let v = match b {
            Block::FullComplex { .. } => kernels::sigma_max(qii)?,
            _ => rho(qii)?,
        };
        lo = lo.max(v);
    }
    Ok(lo)
}

fn keep_better(best: &mut Option<Certified>, c: Option<Certified>) {
    if let Some(c) = c {
        if c.bound.is_finite() && best.as_ref().is_none_or(|b| c.bound < b.bound) {
            *best = Some(c);
        }
    }
}

/// The LMI bound of `kind` with all its data (see the module doc).
pub fn lmi_bound(
    q: MatRef<'_, c64>,
    s: &BlockStructure,
    kind: LmiBoundKind,
    settings: &LmiMuSettings,
    warm: Option<&WarmStart>,
) -> Result<LmiBound, MuError> {
    settings.validate()?;
    s.validate_q(q)?;
    let kind = if s.has_real() {
        kind
    } else {
        LmiBoundKind::OptimalD
    };
    let mixed = kind == LmiBoundKind::MixedDG;
    let no_g: Vec<Option<CMat>> = vec![None; s.len()];
    let x_of = |d: &Scalings| -> Vec<CMat> { d.blocks.iter().map(|r| r.adjoint() * r).collect() };

    // the best certified start: Osborne, Perron, the warm start
    let mut start: Option<Certified> = None;
    let osb = osborne::osborne(q, s, &settings.mu, None)?;
    let per = perron::perron(q, s, &settings.mu, None)?;
    keep_better(&mut start, certify(q, s, &x_of(&osb.d), &no_g)?);
    keep_better(&mut start, certify(q, s, &x_of(&per.d), &no_g)?);
    if let Some(d) = warm.and_then(|w| w.d.as_ref()) {
        d.check(s)?;
        let x = x_of(d);
        keep_better(&mut start, certify(q, s, &x, &no_g)?);
        let n_real = s.blocks().iter().filter(|b| b.is_real()).count();
        if let Some(g) = warm
            .and_then(|w| w.g.as_ref())
            .filter(|g| mixed && g.blocks.len() == n_real)
        {
            let mut it = g.blocks.iter();
            let gs: Vec<Option<CMat>> = s
                .blocks()
                .iter()
                .map(|b| {
                    if b.is_real() {
                        it.next().cloned()
                    } else {
                        None
                    }
                })
                .collect();
            keep_better(&mut start, certify(q, s, &x, &gs)?);
        }
    }
    let mut best = start.ok_or(MuError::NoConvergence {
        what: "LMI bound (no positive definite starting D)",
        size: q.ncols(),
    })?;
    let beta0 = best.bound;

    let mut lo = if mixed { 0.0 } else { d_lower_value(q, s)? };
    if settings.lower_start && beta0 > 0.0 {
        lo = lo.max(lower::lower(q, s, &settings.mu, warm)?.bound);
    }
    lo = lo.min(beta0);

    let t0 = Instant::now();
    let allow = |best: f64| settings.tol.abs * beta0 + settings.tol.rel * best;
    // s at the ends of the bracket, for regula falsi (Illinois: halve the stale end)
    let (mut f_lo, mut hi, mut f_hi): (Option<f64>, f64, Option<f64>) = (None, beta0, None);
    let mut last_side = 0i8;
    // the last two solved (β, s), for a secant step while only one end has an s
    let mut recent: Vec<(f64, f64)> = Vec::new();
    let (mut solves, mut ipm, mut failures) = (0usize, 0usize, 0usize);
    let mut prev_failed = false;
    let mut status = SolveStatus::Converged;
    while best.bound - lo > allow(best.bound) {
        if solves >= settings.max_solves {
            status = SolveStatus::IterationLimit;
            break;
        }
        if failures >= settings.max_failures {
            status = SolveStatus::Stalled;
            break;
        }
        let top = best.bound.min(hi);
        let secant = |(b0, s0): (f64, f64), (b1, s1): (f64, f64)| {
            (s1 != s0).then(|| b1 - s1 * (b1 - b0) / (s1 - s0))
        };
        let guess = if prev_failed {
            None
        } else {
            match (f_lo, f_hi) {
                (Some(a), Some(b)) => secant((lo, a), (hi, b)),
                _ if recent.len() == 2 => secant(recent[0], recent[1]),
                _ => None,
            }
        };
        // a root at or above the certified bound says the optimum is next to it: test
        // just below it (the certification step below)
        let mut beta = match guess {
            Some(b) if b > lo && b < top => b,
            Some(b) if b >= top => top,
            _ => 0.5 * (lo + top),
        };
        // next to the certified bound: test just below it; infeasible there ends the search
        let cert = best.bound - 0.5 * allow(best.bound);
        if beta > cert {
            beta = cert;
        }
        let sol = margin_lmi(q, s, beta, kind, settings)?.solve(&settings.solver)?;
        solves += 1;
        ipm += sol.iterations as usize;
        if let Some(c) = certify(q, s, &sol.x, &sol.g)? {
            if c.bound < best.bound {
                best = c;
            }
        }
        prev_failed = !sol.status.is_solved();
        if prev_failed {
            failures += 1;
            continue;
        }
        recent.push((beta, sol.s));
        if recent.len() > 2 {
            recent.remove(0);
        }
        if sol.s < 0.0 {
            lo = beta;
            f_lo = Some(sol.s);
            if last_side == -1 {
                f_hi = f_hi.map(|v| 0.5 * v);
            }
            last_side = -1;
        } else {
            hi = beta;
            f_hi = Some(sol.s);
            if last_side == 1 {
                f_lo = f_lo.map(|v| 0.5 * v);
            }
            last_side = 1;
        }
    }
    let lmi_time_s = t0.elapsed().as_secs_f64();

    // the reported scalings, and the bound recomputed from exactly them
    let factor_failed = MuError::NoConvergence {
        what: "Cholesky factor of a certified X",
        size: q.ncols(),
    };
    let rs = best
        .x
        .iter()
        .map(|x| upper_factor(x).ok_or(factor_failed.clone()))
        .collect::<Result<Vec<CMat>, MuError>>()?;
    let d = Scalings { blocks: rs };
    let x = x_of(&d);
    let g_blocks: Vec<Option<CMat>> = if mixed {
        s.blocks()
            .iter()
            .zip(&best.g)
            .map(|(b, g)| {
                b.is_real().then(|| {
                    g.clone()
                        .unwrap_or_else(|| CMat::zeros(b.scaling_dim(), b.scaling_dim()))
                })
            })
            .collect()
    } else {
        no_g.clone()
    };
    let bound = certify(q, s, &x, &g_blocks)?.ok_or(factor_failed)?.bound;
    let (xl, xr) = x_lr(s, &x);
    let gf = mixed.then(|| g_full(s, &g_blocks));
    let (lhs, scale) = lmi_lhs(q, &xl, gf.as_ref());
    let b2 = bound * bound;
    let resid = CMat::from_fn(lhs.nrows(), lhs.ncols(), |a, b| {
        let m = lhs[(a, b)] - xr[(a, b)] * b2;
        let mt = lhs[(b, a)].conj() - xr[(b, a)].conj() * b2;
        (m + mt) * 0.5
    });
    let lmax = kernels::herm_eig(resid.as_ref())?
        .0
        .last()
        .copied()
        .unwrap_or(0.0);
    let denom = scale + b2 * frob(&xr);
    let certificate_residual = if denom > 0.0 { lmax / denom } else { 0.0 };
    let (mut emin, mut emax) = (f64::INFINITY, 0.0f64);
    for xi in &x {
        let (ev, _) = kernels::herm_eig(xi.as_ref())?;
        emin = emin.min(ev[0]);
        emax = emax.max(ev[ev.len() - 1]);
    }
    let x_condition = emax / emin;
    if certificate_residual > settings.certificate_tol * x_condition.max(100.0) {
        status = SolveStatus::Stalled;
    }
    let g = mixed.then(|| GScalings {
        blocks: g_blocks.into_iter().flatten().collect(),
    });
    Ok(LmiBound {
        upper: UpperBound {
            center: None,
            bound,
            d,
            g,
            iterations: solves,
            status,
        },
        x,
        beta_lower: lo,
        solves,
        ipm_iterations: ipm,
        lmi_time_s,
        certificate_residual,
        x_condition,
    })
}

/// inf_D σ̄(D_L Q D_R⁻¹) over the commutant by LMIs (real blocks treated as complex).
/// Same signature as the other bounds, with the LMI settings.
pub fn upper_lmi(
    q: MatRef<'_, c64>,
    s: &BlockStructure,
    settings: &LmiMuSettings,
    warm: Option<&WarmStart>,
) -> Result<UpperBound, MuError> {
    Ok(lmi_bound(q, s, LmiBoundKind::OptimalD, settings, warm)?.upper)
}

/// The D–G bound by LMIs; for a structure without real blocks, the optimal-D bound.
pub fn upper_mixed_lmi(
    q: MatRef<'_, c64>,
    s: &BlockStructure,
    settings: &LmiMuSettings,
    warm: Option<&WarmStart>,
) -> Result<UpperBound, MuError> {
    Ok(lmi_bound(q, s, LmiBoundKind::MixedDG, settings, warm)?.upper)
}
