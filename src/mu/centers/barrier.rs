//! The GEVP's constraint S(v) = λ X_R(v) − A(v), A(v) = Qᴴ X_L Q + j(G Q − Qᴴ G^♮), as
//! terms c·U e_xy V of its derivatives, and the log-det barrier of a level λ,
//!
//! Φ(v) = −w ln det S(v) − Σ_i ln det X_i − Σ_real ln det(γ X_i ± G_i),
//!
//! with its gradient (see the parent module for the method).

use super::*;
use crate::mu::search_io::pack_hermitian;

/// One term c·U e_xy V of ∂S/∂v (U = Qᴴ when `u`, V = Q when `v`; scaled by λ when `lam`).
#[derive(Clone, Copy)]
pub(super) struct Term {
    pub(super) coef: c64,
    pub(super) lam: bool,
    pub(super) u: bool,
    pub(super) v: bool,
    pub(super) x: usize,
    pub(super) y: usize,
}

impl Term {
    /// The coefficient at level λ.
    pub(super) fn at(&self, lam: f64) -> c64 {
        if self.lam {
            self.coef * lam
        } else {
            self.coef
        }
    }
}

/// The terms of a whole r×r block of unknowns: entry (a, b) has terms
/// c·U e_{xo+a, yo+b} V (a full block's single unknown is kept generic: `full`).
pub(super) struct Group {
    pub(super) off: usize,
    pub(super) r: usize,
    pub(super) full: bool,
    pub(super) terms: Vec<BTerm>,
}

#[derive(Clone, Copy)]
pub(super) struct BTerm {
    pub(super) coef: c64,
    pub(super) lam: bool,
    pub(super) u: bool,
    pub(super) v: bool,
    pub(super) xo: usize,
    pub(super) yo: usize,
}

/// How one real unknown enters the elementary entries (the complex entries z of the X and
/// G blocks): z = P v with P's coefficients 1 and ±i.
#[derive(Clone, Copy)]
pub(super) enum Unknown {
    /// a diagonal entry of a Hermitian block, or a full block's scalar: z_e = v
    Diag(usize),
    /// the real part of an off-diagonal pair: z_a += v, z_b += v
    Re(usize, usize),
    /// the imaginary part of an off-diagonal pair: z_a += i v, z_b −= i v
    Im(usize, usize),
}

impl Unknown {
    /// Σ_e P_e x_e over the entries this unknown sets (a row of x·P).
    pub(super) fn pick(self, x: &[c64]) -> c64 {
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
pub(super) struct Local {
    pub(super) dim: usize,
    /// (offset, coef)
    pub(super) parts: Vec<(usize, f64)>,
}

impl Local {
    /// out_e += c·tr(∂C/∂z_e Y) for the entries e of its parts (entry (a, b) of a part
    /// gets c·k·Y_ba): with Y = C⁻¹ and c = −1 the gradient of −ln det C, with
    /// Y = C⁻¹ C(d) C⁻¹ and c = 1 its Hessian times d.
    pub(super) fn add_read_off(&self, y: &CMat, c: f64, out: &mut [c64]) {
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
    pub(super) q: MatRef<'a, c64>,
    /// Q row-major (row y at y·ncols), for the row updates of `s_matrix`
    pub(super) q_rows: Vec<c64>,
    pub(super) s: &'a BlockStructure,
    /// per structure block: offset of X_i's unknowns
    pub(super) x_off: Vec<usize>,
    /// (structure block, r, offset) of the G blocks
    pub(super) g_blocks: Vec<(usize, usize, usize)>,
    /// number of real unknowns (= elementary entries)
    pub(super) m: usize,
    pub(super) terms: Vec<Vec<Term>>,
    pub(super) groups: Vec<Group>,
    pub(super) locals: Vec<Local>,
    /// real unknown → the elementary entries it sets
    pub(super) pmap: Vec<Unknown>,
    /// the normalisation tr X_R = aᵀv
    pub(super) norm_a: Vec<f64>,
}

pub(super) const Z: c64 = c64 { re: 0.0, im: 0.0 };

pub(super) fn block_dim(s: &BlockStructure, i: usize) -> usize {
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
    pub(super) fn elementary(&self, v: &[f64]) -> Vec<c64> {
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
    pub(super) fn s_matrix(&self, z: &[c64], lam: f64) -> CMat {
        s_matrix_widest(self, z, lam)
    }

    #[inline(always)]
    pub(super) fn s_matrix_portable(&self, z: &[c64], lam: f64) -> CMat {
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

    pub(super) fn local_matrix(&self, l: &Local, z: &[c64]) -> CMat {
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

    pub(super) fn s_matrix_xr(&self, z: &[c64]) -> CMat {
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
    pub(super) fn barrier(&self, v: &[f64], lam: f64, w: f64) -> f64 {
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
    pub(super) fn gradient(
        &self,
        v: &[f64],
        lam: f64,
        w: f64,
    ) -> Option<(Vec<f64>, f64, Curvature)> {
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
    pub(super) fn read_off(&self, t: &Products, lam: f64, c: f64) -> Vec<c64> {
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
    pub(super) fn products(&self, t: CMat) -> Products {
        let tqh = &t * self.q.adjoint();
        // T is Hermitian: Q T = (T Qᴴ)ᴴ
        let qt = tqh.adjoint().to_owned();
        let qtqh = self.q * &tqh;
        Products([t, tqh, qt, qtqh])
    }

    /// Real unknowns of X blocks (one per structure block; 1×1 for a full block) and G
    /// blocks (one per real block when `with_g`).
    pub fn pack(&self, x: &[CMat], g: Option<&[CMat]>) -> Vec<f64> {
        let mut v = vec![0.0; self.m];
        let mut put = |o: usize, mm: &CMat| pack_hermitian(mm, &mut v[o..]);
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

    pub(super) fn normalize(&self, v: &mut [f64]) {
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
}

kernels::widest_simd! {
    /// [`Gevp::s_matrix`] in the widest vector instructions of this CPU.
    fn s_matrix_widest(g: &Gevp<'_>, z: &[c64], lam: f64) -> CMat => Gevp::s_matrix_portable
}

/// V T U for U ∈ {I, Qᴴ}, V ∈ {I, Q} of a Hermitian T: [T, T Qᴴ, Q T, Q T Qᴴ].
pub(super) struct Products(pub(super) [CMat; 4]);

impl Products {
    pub(super) fn at(&self, v: bool, u: bool) -> &CMat {
        &self.0[(v as usize) * 2 + u as usize]
    }
}

/// What the barrier's second derivatives at a point need from its first: the products of
/// W = S⁻¹, and C_i⁻¹ of every local constraint.
pub(super) struct Curvature {
    pub(super) mats: Products,
    pub(super) local_inv: Vec<CMat>,
}

pub(super) fn logdet(l: &CMat) -> f64 {
    (0..l.nrows()).map(|k| 2.0 * l[(k, k)].re.ln()).sum()
}

/// Lower Cholesky factor (sequential), None unless positive definite.
pub(super) fn chol(mut a: CMat) -> Option<CMat> {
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
pub(super) fn chol_solve(l: &CMat, rhs: &mut CMat) {
    let mut mem = MemBuffer::new(faer::dyn_stack::StackReq::EMPTY);
    faer::linalg::cholesky::llt::solve::solve_in_place(
        l.as_ref(),
        rhs.as_mut(),
        Par::Seq,
        MemStack::new(&mut mem),
    );
}

/// rhs ← L⁻¹ rhs.
pub(super) fn chol_lower_solve(l: &CMat, rhs: &mut CMat) {
    faer::linalg::triangular_solve::solve_lower_triangular_in_place(
        l.as_ref(),
        rhs.as_mut(),
        Par::Seq,
    );
}
