//! Residualization (singular perturbation) of chosen states x_r with ẋ_r = 0:
//! x_r = −A_rr⁻¹ (A_rk x_k + B_r u), so that
//! A' = A_kk − A_kr A_rr⁻¹ A_rk, B' = B_k − A_kr A_rr⁻¹ B_r,
//! C' = C_k − C_r A_rr⁻¹ A_rk, D' = D − C_r A_rr⁻¹ B_r.
//! The reduced model has the same DC gain as the full one. With r = (η, η̇) this is the
//! rigid-body model G_rigid of the seed (its Fig. 6): η̇ = η̈ = 0.

#![allow(non_snake_case)]

use super::{ModelError, StateSpace};
use crate::linalg::RMat;
use faer::Mat;

fn sub(m: &RMat, rows: &[usize], cols: &[usize]) -> RMat {
    Mat::from_fn(rows.len(), cols.len(), |i, j| m[(rows[i], cols[j])])
}

impl StateSpace {
    /// Eliminates the named states by residualization (DC gain preserved).
    pub fn residualize(&self, names: &[&str]) -> Result<StateSpace, ModelError> {
        let mut r = Vec::with_capacity(names.len());
        for name in names {
            let i = self.state_index(name)?;
            if r.contains(&i) {
                return Err(ModelError::DuplicateName {
                    kind: "residualized state",
                    name: name.to_string(),
                });
            }
            r.push(i);
        }
        let n = self.n_states();
        let k: Vec<usize> = (0..n).filter(|i| !r.contains(i)).collect();
        let all_in: Vec<usize> = (0..self.n_inputs()).collect();
        let all_out: Vec<usize> = (0..self.n_outputs()).collect();
        let (A, B, C, D) = (self.a(), self.b(), self.c(), self.d());
        let Arr = sub(A, &r, &r);
        let singular = || ModelError::SingularResidualization {
            states: names.join(", "),
        };
        // A_rr must be safely invertible: compare its smallest singular value to its norm
        if !r.is_empty() {
            let s = Arr.singular_values().map_err(|_| singular())?;
            let (hi, lo) = (s[0], s[s.len() - 1]);
            if lo.is_nan() || lo <= 1e-13 * hi.max(f64::MIN_POSITIVE) {
                return Err(singular());
            }
        }
        let lu = Arr.partial_piv_lu();
        use faer::linalg::solvers::Solve;
        let Arr_inv_Ark = lu.solve(sub(A, &r, &k));
        let Arr_inv_Br = lu.solve(sub(B, &r, &all_in));
        let Akr = sub(A, &k, &r);
        let Cr = sub(C, &all_out, &r);
        let A2 = sub(A, &k, &k) - &Akr * &Arr_inv_Ark;
        let B2 = sub(B, &k, &all_in) - &Akr * &Arr_inv_Br;
        let C2 = sub(C, &all_out, &k) - &Cr * &Arr_inv_Ark;
        let D2 = D - &Cr * &Arr_inv_Br;
        StateSpace::with_names(
            A2,
            B2,
            C2,
            D2,
            k.iter().map(|&i| self.states()[i].clone()).collect(),
            self.inputs().to_vec(),
            self.outputs().to_vec(),
        )
    }
}
