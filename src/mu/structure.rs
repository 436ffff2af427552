//! The uncertainty structure Δ (seed Eq. (8)): Δ = diag(Δ_1, …, Δ_K) with each Δ_i one of
//! a repeated real scalar δ_i I_r (δ_i ∈ ℝ), a repeated complex scalar δ_i I_r (δ_i ∈ ℂ), or
//! a full complex block Δ_i ∈ ℂ^{rows_i × cols_i}.
//!
//! Δ is (Σ rows_i) × (Σ cols_i), so the matrix Q it closes the loop around in
//! det(I − QΔ) = 0 is (Σ cols_i) × (Σ rows_i): block i of Δ reads rows `q_rows(i)` of Q's
//! output and feeds columns `q_cols(i)` of Q's input. Q is square only when every full block
//! is. The scalings that commute with Δ act on Q as D_L Q D_R⁻¹ with the same D_i on both
//! sides of a scalar block (r×r, invertible) and d_i I_{cols_i} / d_i I_{rows_i} on the two
//! sides of a full block.

use std::ops::Range;

use faer::{c64, MatRef};

use crate::linalg::CMat;

use super::MuError;

/// One block of the structure.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Block {
    /// δ I_repeat with δ real.
    RealScalar { repeat: usize },
    /// δ I_repeat with δ complex.
    ComplexScalar { repeat: usize },
    /// A full complex rows × cols block.
    FullComplex { rows: usize, cols: usize },
}

impl Block {
    /// Rows of this block of Δ.
    pub fn rows(&self) -> usize {
        match *self {
            Block::RealScalar { repeat } | Block::ComplexScalar { repeat } => repeat,
            Block::FullComplex { rows, .. } => rows,
        }
    }
    /// Columns of this block of Δ.
    pub fn cols(&self) -> usize {
        match *self {
            Block::RealScalar { repeat } | Block::ComplexScalar { repeat } => repeat,
            Block::FullComplex { cols, .. } => cols,
        }
    }
    pub fn is_real(&self) -> bool {
        matches!(self, Block::RealScalar { .. })
    }
    pub fn is_scalar(&self) -> bool {
        !matches!(self, Block::FullComplex { .. })
    }
    /// Size of the block's D scaling: r×r for a repeated scalar, 1×1 (d·I) for a full block.
    pub fn scaling_dim(&self) -> usize {
        match *self {
            Block::RealScalar { repeat } | Block::ComplexScalar { repeat } => repeat,
            Block::FullComplex { .. } => 1,
        }
    }
}

/// One block's value when a structured Δ is assembled.
#[derive(Debug, Clone, PartialEq)]
pub enum DeltaPart {
    Real(f64),
    Complex(c64),
    Full(CMat),
}

/// A validated block structure: non-empty, every size ≥ 1, with the offsets of each block.
#[derive(Debug, Clone, PartialEq)]
pub struct BlockStructure {
    blocks: Vec<Block>,
    /// offsets into Q's rows (= Δ's columns), length K + 1
    row_off: Vec<usize>,
    /// offsets into Q's columns (= Δ's rows), length K + 1
    col_off: Vec<usize>,
}

impl BlockStructure {
    pub fn new(blocks: Vec<Block>) -> Result<Self, MuError> {
        if blocks.is_empty() {
            return Err(MuError::EmptyStructure);
        }
        let mut row_off = vec![0];
        let mut col_off = vec![0];
        for (index, b) in blocks.iter().enumerate() {
            match *b {
                Block::RealScalar { repeat: 0 } | Block::ComplexScalar { repeat: 0 } => {
                    return Err(MuError::ZeroSizeBlock {
                        index,
                        what: "repeat",
                    })
                }
                Block::FullComplex { rows: 0, .. } => {
                    return Err(MuError::ZeroSizeBlock {
                        index,
                        what: "rows",
                    })
                }
                Block::FullComplex { cols: 0, .. } => {
                    return Err(MuError::ZeroSizeBlock {
                        index,
                        what: "cols",
                    })
                }
                _ => {}
            }
            row_off.push(row_off.last().unwrap() + b.cols());
            col_off.push(col_off.last().unwrap() + b.rows());
        }
        Ok(Self {
            blocks,
            row_off,
            col_off,
        })
    }

    pub fn blocks(&self) -> &[Block] {
        &self.blocks
    }
    pub fn len(&self) -> usize {
        self.blocks.len()
    }
    /// Always false for a validated structure; present for the `len` convention.
    pub fn is_empty(&self) -> bool {
        self.blocks.is_empty()
    }
    /// The shape Q must have: (Σ cols_i, Σ rows_i).
    pub fn q_shape(&self) -> (usize, usize) {
        (*self.row_off.last().unwrap(), *self.col_off.last().unwrap())
    }
    /// The shape of Δ: (Σ rows_i, Σ cols_i).
    pub fn delta_shape(&self) -> (usize, usize) {
        let (r, c) = self.q_shape();
        (c, r)
    }
    /// Rows of Q that block i reads (its columns in Δ).
    pub fn q_rows(&self, i: usize) -> Range<usize> {
        self.row_off[i]..self.row_off[i + 1]
    }
    /// Columns of Q that block i feeds (its rows in Δ).
    pub fn q_cols(&self, i: usize) -> Range<usize> {
        self.col_off[i]..self.col_off[i + 1]
    }
    pub fn has_real(&self) -> bool {
        self.blocks.iter().any(Block::is_real)
    }
    pub fn all_real(&self) -> bool {
        self.blocks.iter().all(Block::is_real)
    }
    /// Σ of the D-scaling block sizes.
    pub fn scaling_dims(&self) -> Vec<usize> {
        self.blocks.iter().map(Block::scaling_dim).collect()
    }

    /// Check that Q has the shape the structure needs and only finite entries.
    pub fn validate_q(&self, q: MatRef<'_, c64>) -> Result<(), MuError> {
        let (er, ec) = self.q_shape();
        if q.nrows() != er || q.ncols() != ec {
            return Err(MuError::Dimension {
                rows: q.nrows(),
                cols: q.ncols(),
                expected_rows: er,
                expected_cols: ec,
            });
        }
        match crate::linalg::first_non_finite(q) {
            Some((row, col)) => Err(MuError::NonFinite { row, col }),
            None => Ok(()),
        }
    }

    /// Build Δ = diag(parts) with the structure's shapes.
    pub fn assemble(&self, parts: &[DeltaPart]) -> Result<CMat, MuError> {
        self.assemble_imp(parts, false)
    }

    /// As [`Self::assemble`] but a real block may take a complex value (the real blocks
    /// "treated as complex" of the complex bounds and of the power-iteration seeds).
    pub(crate) fn assemble_complexified(&self, parts: &[DeltaPart]) -> Result<CMat, MuError> {
        self.assemble_imp(parts, true)
    }

    fn assemble_imp(&self, parts: &[DeltaPart], complex_real: bool) -> Result<CMat, MuError> {
        if parts.len() != self.len() {
            return Err(MuError::Parts {
                reason: format!("{} parts for {} blocks", parts.len(), self.len()),
            });
        }
        let (dr, dc) = self.delta_shape();
        let mut d = CMat::zeros(dr, dc);
        for (i, (b, p)) in self.blocks.iter().zip(parts).enumerate() {
            let (r0, c0) = (self.col_off[i], self.row_off[i]);
            match (b, p) {
                (Block::RealScalar { repeat }, DeltaPart::Real(x)) => {
                    if !x.is_finite() {
                        return Err(MuError::Parts {
                            reason: format!("block {i}: non-finite value"),
                        });
                    }
                    for k in 0..*repeat {
                        d[(r0 + k, c0 + k)] = c64::new(*x, 0.0);
                    }
                }
                (Block::ComplexScalar { repeat }, DeltaPart::Complex(z))
                | (Block::RealScalar { repeat }, DeltaPart::Complex(z))
                    if complex_real || !b.is_real() =>
                {
                    if !(z.re.is_finite() && z.im.is_finite()) {
                        return Err(MuError::Parts {
                            reason: format!("block {i}: non-finite value"),
                        });
                    }
                    for k in 0..*repeat {
                        d[(r0 + k, c0 + k)] = *z;
                    }
                }
                (Block::FullComplex { rows, cols }, DeltaPart::Full(m)) => {
                    if m.nrows() != *rows || m.ncols() != *cols {
                        return Err(MuError::Parts {
                            reason: format!(
                                "block {i} is {rows}×{cols} but its part is {}×{}",
                                m.nrows(),
                                m.ncols()
                            ),
                        });
                    }
                    for c in 0..*cols {
                        for r in 0..*rows {
                            d[(r0 + r, c0 + c)] = m[(r, c)];
                        }
                    }
                }
                _ => {
                    return Err(MuError::Parts {
                        reason: format!("block {i} is {b:?} but its part is of another kind"),
                    })
                }
            }
        }
        Ok(d)
    }

    /// How far `delta` is from having this structure: the largest absolute entry that would
    /// have to change (entries off the blocks, a scalar block's departure from δ·I, the
    /// imaginary part of a real block). 0 for a structured Δ; `f64::INFINITY` on a shape
    /// mismatch.
    pub fn structure_defect(&self, delta: MatRef<'_, c64>) -> f64 {
        if (delta.nrows(), delta.ncols()) != self.delta_shape() {
            return f64::INFINITY;
        }
        let mut owner_r = vec![0usize; delta.nrows()];
        let mut owner_c = vec![0usize; delta.ncols()];
        for i in 0..self.len() {
            for r in self.q_cols(i) {
                owner_r[r] = i;
            }
            for c in self.q_rows(i) {
                owner_c[c] = i;
            }
        }
        let mut worst: f64 = 0.0;
        for c in 0..delta.ncols() {
            for r in 0..delta.nrows() {
                if owner_r[r] != owner_c[c] {
                    worst = worst.max(delta[(r, c)].norm());
                }
            }
        }
        for (i, b) in self.blocks.iter().enumerate() {
            if !b.is_scalar() {
                continue;
            }
            let (r0, c0) = (self.col_off[i], self.row_off[i]);
            let n = b.rows();
            let mean: c64 = (0..n).map(|k| delta[(r0 + k, c0 + k)]).sum::<c64>() / n as f64;
            for k in 0..n {
                for l in 0..n {
                    let want = if k == l { mean } else { c64::new(0.0, 0.0) };
                    worst = worst.max((delta[(r0 + k, c0 + l)] - want).norm());
                }
            }
            if b.is_real() {
                worst = worst.max(mean.im.abs());
            }
        }
        worst
    }
}
