//! The LMI description as clarabel's standard form
//!
//! min ½xᵀPx + qᵀx  s.t.  Ax + s = b,  s ∈ K,
//!
//! with P = 0 and q = c. Rows come in this order: the equalities (one zero cone), the
//! inequalities (one nonnegative cone, s = rhs − a·x ≥ 0), then one
//! `PSDTriangleConeT` per LMI with s = svec(F0 + Σ x_i F_i), i.e. b = svec(F0) and
//! column i of A holding −svec(F_i) — of the real embedding when the LMI is complex.

#![allow(non_snake_case)]

use std::ops::Range;

use clarabel::algebra::CscMatrix;
use clarabel::solver::SupportedConeT;

use super::problem::{LinearConstraint, Lmi, LmiProblem};
use super::svec::{svec_index, svec_len, SQRT2};

/// What a range of rows of [`ClarabelData`] poses.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum RowKind {
    Equalities,
    Inequalities,
    /// LMI number `index`, as a PSD cone of order `cone_order` (`2·order` when
    /// `embedded` in the real form of a complex LMI).
    Lmi {
        index: usize,
        cone_order: usize,
        embedded: bool,
    },
}

/// A contiguous range of rows and what it poses.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RowBlock {
    pub kind: RowKind,
    pub rows: Range<usize>,
}

/// clarabel's problem data, with the map from rows back to constraints.
#[derive(Debug, Clone)]
pub struct ClarabelData {
    pub P: CscMatrix<f64>,
    pub q: Vec<f64>,
    pub A: CscMatrix<f64>,
    pub b: Vec<f64>,
    pub cones: Vec<SupportedConeT<f64>>,
    /// One block per cone, in the order of `cones`.
    pub blocks: Vec<RowBlock>,
}

impl ClarabelData {
    /// The slack `s = b − A x` (the vector that must lie in the cones).
    pub fn slack(&self, x: &[f64]) -> Vec<f64> {
        assert_eq!(x.len(), self.A.n, "slack: x has the wrong length");
        let mut s = self.b.clone();
        for (j, &xj) in x.iter().enumerate() {
            for k in self.A.colptr[j]..self.A.colptr[j + 1] {
                s[self.A.rowval[k]] -= self.A.nzval[k] * xj;
            }
        }
        s
    }

    /// The block of LMI number `index`.
    pub fn lmi_block(&self, index: usize) -> Option<&RowBlock> {
        self.blocks
            .iter()
            .find(|b| matches!(b.kind, RowKind::Lmi { index: i, .. } if i == index))
    }
}

/// Triplets of one matrix of an LMI as `svec` rows (offset by `row0`), times `sign`.
fn push_svec(
    lmi_matrix: &super::problem::SparseHermitian,
    embedded: bool,
    row0: usize,
    sign: f64,
    mut push: impl FnMut(usize, f64),
) {
    let n = lmi_matrix.order();
    for &(i, j, v) in lmi_matrix.entries() {
        let w = if i == j { 1.0 } else { SQRT2 };
        if v.re != 0.0 {
            push(row0 + svec_index(i, j), sign * w * v.re);
            if embedded {
                push(row0 + svec_index(n + i, n + j), sign * w * v.re);
            }
        }
        // E(H) = [A −B; B A]: for i < j the upper-right block holds −B_ij at (i, n+j)
        // and −B_ji = B_ij at (j, n+i); both are off-diagonal in the order-2n matrix.
        if embedded && i != j && v.im != 0.0 {
            push(row0 + svec_index(i, n + j), -sign * SQRT2 * v.im);
            push(row0 + svec_index(j, n + i), sign * SQRT2 * v.im);
        }
    }
}

fn push_linear(
    rows: &[LinearConstraint],
    row0: usize,
    b: &mut [f64],
    triplets: &mut (Vec<usize>, Vec<usize>, Vec<f64>),
) {
    for (r, c) in rows.iter().enumerate() {
        b[row0 + r] = c.rhs;
        for &(k, a) in &c.coefficients {
            triplets.0.push(row0 + r);
            triplets.1.push(k);
            triplets.2.push(a);
        }
    }
}

impl LmiProblem {
    /// clarabel's `P, q, A, b, cones` for this problem (pure; nothing is solved).
    pub fn to_clarabel(&self) -> ClarabelData {
        let n = self.n_vars();
        let (neq, nin) = (self.equalities().len(), self.inequalities().len());
        let lmi_rows: Vec<usize> = self
            .lmis()
            .iter()
            .map(|l| svec_len(l.cone_order()))
            .collect();
        let m = neq + nin + lmi_rows.iter().sum::<usize>();
        let mut b = vec![0.0; m];
        let mut t = (Vec::new(), Vec::new(), Vec::new());
        let mut cones = Vec::new();
        let mut blocks = Vec::new();

        push_linear(self.equalities(), 0, &mut b, &mut t);
        if neq > 0 {
            cones.push(SupportedConeT::ZeroConeT(neq));
            blocks.push(RowBlock {
                kind: RowKind::Equalities,
                rows: 0..neq,
            });
        }
        push_linear(self.inequalities(), neq, &mut b, &mut t);
        if nin > 0 {
            cones.push(SupportedConeT::NonnegativeConeT(nin));
            blocks.push(RowBlock {
                kind: RowKind::Inequalities,
                rows: neq..neq + nin,
            });
        }
        let mut row0 = neq + nin;
        for (index, (lmi, &len)) in self.lmis().iter().zip(&lmi_rows).enumerate() {
            push_lmi(lmi, row0, &mut b, &mut t);
            let cone_order = lmi.cone_order();
            cones.push(SupportedConeT::PSDTriangleConeT(cone_order));
            blocks.push(RowBlock {
                kind: RowKind::Lmi {
                    index,
                    cone_order,
                    embedded: !lmi.is_real(),
                },
                rows: row0..row0 + len,
            });
            row0 += len;
        }
        let mut A = CscMatrix::new_from_triplets(m, n, t.0, t.1, t.2);
        // Coefficients that cancelled when summed are structural zeros; drop them so
        // clarabel's chordal analysis sees the true sparsity.
        A.dropzeros();
        ClarabelData {
            P: CscMatrix::zeros((n, n)),
            q: self.objective().to_vec(),
            A,
            b,
            cones,
            blocks,
        }
    }
}

fn push_lmi(lmi: &Lmi, row0: usize, b: &mut [f64], t: &mut (Vec<usize>, Vec<usize>, Vec<f64>)) {
    let embedded = !lmi.is_real();
    push_svec(lmi.constant(), embedded, row0, 1.0, |r, v| b[r] += v);
    for (k, f) in lmi.terms() {
        push_svec(f, embedded, row0, -1.0, |r, v| {
            t.0.push(r);
            t.1.push(*k);
            t.2.push(v);
        });
    }
}
