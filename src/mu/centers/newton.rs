//! The Newton step on the barrier Φ of a level (parent module): the Hessian
//! H_pq = w tr(W ∂S_p W ∂S_q) + (local parts), W = S⁻¹, assembled from the terms, its
//! Cholesky factor (scaled, with ridges where it is not numerically definite), and the
//! step d minimising ½dᵀHd + gᵀd on the normalisation aᵀd = 0, directly or by projected
//! conjugate gradients preconditioned with the last factor.

use super::*;

/// How the search finds its Newton steps: the factor kept as preconditioner, whether
/// conjugate gradients are used (see [`PCG_MIN_RATIO`]), the level at which H was last
/// factored (convergence is claimed only there, see the parent module), and whether the
/// next step must be exact.
pub(super) struct Steps {
    pub(super) work: NewtonWork,
    pub(super) use_pcg: bool,
    pub(super) factored_at: f64,
    pub(super) force_exact: bool,
}

impl Steps {
    /// No factor yet, for m unknowns and Q with `ncols` columns: conjugate gradients where
    /// m³ ≥ [`PCG_MIN_RATIO`]·ncols³.
    pub(super) fn new(m: usize, ncols: usize) -> Self {
        Self {
            work: NewtonWork::new(),
            use_pcg: (m as f64).powi(3) >= PCG_MIN_RATIO * (ncols as f64).powi(3),
            factored_at: f64::NAN,
            force_exact: false,
        }
    }
}

impl<'a> Gevp<'a> {
    /// The Newton step −H⁻¹g on aᵀd = 0: by conjugate gradients preconditioned with the
    /// last factored Hessian (H d costs O(n³ + m), assembling and factoring H O(m²) and
    /// O(m³)), refactored when they do not converge quickly; None if H cannot be factored.
    pub(super) fn newton_step(
        &self,
        g: &[f64],
        cur: &Curvature,
        lam: f64,
        w: f64,
        steps: &mut Steps,
    ) -> Option<Vec<f64>> {
        let pre = (steps.work.precond.as_ref()).filter(|_| steps.use_pcg && !steps.force_exact);
        steps.force_exact = false;
        let inexact = pre.and_then(|pre| {
            pcg(
                pre,
                g,
                |p| self.hessian_times(cur, lam, w, p),
                PCG_TOL,
                PCG_MAX_ITER,
            )
        });
        if inexact.is_some() {
            return inexact;
        }
        let work = &mut steps.work;
        self.hessian(cur, lam, w, work);
        let storage = work.factor_storage();
        let chol = ScaledCholesky::new(&work.h, self.m, storage, &mut work.ridge_at)?;
        let pre = Precond::new(chol, &self.norm_a);
        let mut d = pre.project_solve(g);
        d.iter_mut().for_each(|x| *x = -*x);
        work.precond = Some(pre);
        steps.factored_at = lam;
        Some(d)
    }

    /// v + t d for the first t = 1, ½, ¼, … (`line_search_halvings` of them) that lowers
    /// the barrier Φ₀ by at least `armijo`·t·δ² (δ² = −gᵀd, the squared decrement); None
    /// if none does.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn line_search(
        &self,
        v: &[f64],
        d: &[f64],
        lam: f64,
        w: f64,
        phi0: f64,
        dec2: f64,
        st: &CentersSettings,
    ) -> Option<Vec<f64>> {
        let mut t = 1.0;
        for _ in 0..st.line_search_halvings {
            let vt: Vec<f64> = v.iter().zip(d).map(|(a, b)| a + t * b).collect();
            let phi = self.barrier(&vt, lam, w);
            if phi <= phi0 - st.armijo * t * dec2 {
                return Some(vt);
            }
            t *= 0.5;
        }
        None
    }

    /// The Hessian of Φ at the point of `cur` into `work.h` (dense row-major m×m, upper
    /// triangle only).
    pub(super) fn hessian(&self, cur: &Curvature, lam: f64, w: f64, work: &mut NewtonWork) {
        hessian_widest(self, cur, lam, w, work)
    }

    #[inline(always)]
    pub(super) fn hessian_portable(
        &self,
        cur: &Curvature,
        lam: f64,
        w: f64,
        work: &mut NewtonWork,
    ) {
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
        let kron = &mut work.kron;
        for (l, y) in self.locals.iter().zip(&cur.local_inv) {
            let d = l.dim;
            // ∂²(−ln det C)/∂z_ab ∂z_cd = Y_bc Y_da (Y = C⁻¹), the same for every pair of
            // parts up to the product of their coefficients
            kron.clear();
            kron.extend((0..d * d).flat_map(|ab| {
                let (a, b) = (ab / d, ab % d);
                (0..d * d).map(move |cd| y[(b, cd / d)] * y[(cd % d, a)])
            }));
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
        let row = &mut work.row;
        row.clear();
        row.resize(m, Z);
        for e in 0..m {
            let hrow = &mut hh[e * m..(e + 1) * m];
            for (r, pm) in row.iter_mut().zip(&self.pmap) {
                *r = pm.pick(hrow);
            }
            hrow.copy_from_slice(row);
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
    pub(super) fn hessian_times(&self, cur: &Curvature, lam: f64, w: f64, d: &[f64]) -> Vec<f64> {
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
}

kernels::widest_simd! {
    /// [`Gevp::hessian`] in the widest vector instructions of this CPU.
    pub(super) fn hessian_widest(
        g: &Gevp<'_>,
        cur: &Curvature,
        lam: f64,
        w: f64,
        work: &mut NewtonWork,
    ) => Gevp::hessian_portable
}

/// The ridges tried, in order, on the unit-diagonal scaled Hessian.
pub(super) const RIDGES: [f64; 6] = [0.0, 1e-14, 1e-12, 1e-10, 1e-8, 1e-6];

/// The Newton system's Hessian, factored as H = S L Lᵀ S with S = diag(H)^{-1/2} (Jacobi
/// scaling: the D and G unknowns span many orders of magnitude, and an unscaled Cholesky
/// fails on round-off long before H stops being positive definite) and, if even the scaled
/// matrix is not numerically positive definite, the smallest of [`RIDGES`] that makes it
/// so, searched from just below the last one that worked: the step stays a descent
/// direction.
pub(super) struct ScaledCholesky {
    pub(super) l: Mat<f64>,
    pub(super) scale: Vec<f64>,
}

/// Where in RIDGES a factorization starts. Consecutive Hessians are alike, so it starts at
/// the last ridge that worked, and one below it only every [`RIDGE_RETRY_EVERY`]-th time:
/// starting one below every time failed on ~40 % of the factorizations of analyze's
/// D–G solves, each a whole wasted Cholesky.
#[derive(Default)]
pub(super) struct RidgeAt {
    pub(super) last: usize,
    pub(super) since_lower: usize,
}

/// See [`RidgeAt`].
pub(super) const RIDGE_RETRY_EVERY: usize = 4;

impl RidgeAt {
    pub(super) fn first(&mut self) -> usize {
        self.since_lower += 1;
        if self.since_lower >= RIDGE_RETRY_EVERY {
            self.since_lower = 0;
            self.last.saturating_sub(1)
        } else {
            self.last
        }
    }
    pub(super) fn worked(&mut self, k: usize) {
        self.last = k;
    }
}

/// The Newton step's large buffers, kept across steps: allocating them afresh (m² complex
/// entries, 1.9 MB at m = 346) cost page faults and zeroing on every step. Their storage
/// (not their contents: each solve starts from nothing, so results do not depend on
/// which thread ran what before) also outlives the solve, in [`SPARE_BUFFERS`].
pub(super) struct NewtonWork {
    pub(super) hh: Vec<c64>,
    pub(super) h: Vec<f64>,
    /// The last factored Hessian, the preconditioner of the next steps.
    pub(super) precond: Option<Precond>,
    /// Storage for the first factorization while there is no `precond` to reuse.
    pub(super) spare_l: Mat<f64>,
    /// Where the next factorization starts in RIDGES (see [`RidgeAt`]).
    pub(super) ridge_at: RidgeAt,
    /// The Hessian's scratch: one local constraint's Kronecker block (d⁴ entries, 64 kB
    /// for an 8-fold repeated block) and one row of the change to the real unknowns.
    pub(super) kron: Vec<c64>,
    pub(super) row: Vec<c64>,
}

/// The storage of [`NewtonWork`]'s buffers (hh, h, the Cholesky factor), per thread:
/// a sweep runs two searches per frequency, and megabytes taken afresh for each come from
/// the system (page faults and zeroing) every time.
pub(super) type Buffers = (Vec<c64>, Vec<f64>, Mat<f64>);

thread_local! {
    /// See [`Buffers`].
    static SPARE_BUFFERS: std::cell::Cell<Option<Buffers>> = const { std::cell::Cell::new(None) };
}

impl NewtonWork {
    pub(super) fn new() -> Self {
        let (hh, h, spare_l) = SPARE_BUFFERS
            .take()
            .unwrap_or_else(|| (Vec::new(), Vec::new(), Mat::new()));
        Self {
            hh,
            h,
            precond: None,
            spare_l,
            ridge_at: RidgeAt::default(),
            kron: Vec::new(),
            row: Vec::new(),
        }
    }

    /// The storage for the next factorization: the last factor's, else the spare.
    pub(super) fn factor_storage(&mut self) -> Mat<f64> {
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
    pub(super) fn new(h: &[f64], m: usize, mut l: Mat<f64>, at: &mut RidgeAt) -> Option<Self> {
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
    pub(super) fn solve(&self, x: &mut [f64]) {
        x.iter_mut().zip(&self.scale).for_each(|(x, s)| *x *= s);
        substitute(&self.l, x);
        x.iter_mut().zip(&self.scale).for_each(|(x, s)| *x *= s);
    }
}

kernels::widest_simd! {
    /// x ← (L Lᵀ)⁻¹ x for the lower-triangular `l`. These substitutions were a fifth of a
    /// D–G sweep's profile in SSE2; with AVX-512 the sweep's stretches ran 4–12 % faster.
    pub(super) fn substitute(l: &Mat<f64>, x: &mut [f64]) => substitute_portable
}

/// Forward and back substitution on L's contiguous columns.
#[inline(always)]
pub(super) fn substitute_portable(l: &Mat<f64>, x: &mut [f64]) {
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
pub(super) struct Precond {
    pub(super) chol: ScaledCholesky,
    pub(super) ha: Vec<f64>,
    pub(super) aha: f64,
}

impl Precond {
    pub(super) fn new(chol: ScaledCholesky, a: &[f64]) -> Self {
        let mut ha = a.to_vec();
        chol.solve(&mut ha);
        let aha = dot(a, &ha);
        Self { chol, ha, aha }
    }

    /// H⁻¹r projected onto aᵀx = 0 in H's metric: H⁻¹r − H⁻¹a (aᵀH⁻¹r)/(aᵀH⁻¹a). With r
    /// the gradient, its negative is the Newton step on aᵀd = 0.
    pub(super) fn project_solve(&self, r: &[f64]) -> Vec<f64> {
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
pub(super) fn dot_wide(a: &[f64], b: &[f64]) -> f64 {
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
pub(super) fn pcg(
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
