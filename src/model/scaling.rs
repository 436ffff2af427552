//! Signal scaling G_s = S_out⁻¹ G S_in with S = diag(scales): each scale is the largest
//! expected change of its signal, so that scaled signals are of order one
//! (B_s = B S_in, C_s = S_out⁻¹ C, D_s = S_out⁻¹ D S_in; A and the states unchanged).

#![allow(non_snake_case)]

use super::{ModelError, StateSpace};
use faer::Mat;

impl StateSpace {
    /// The scaled model S_out⁻¹ G S_in.
    pub fn scaled(
        &self,
        input_scale: &[f64],
        output_scale: &[f64],
    ) -> Result<StateSpace, ModelError> {
        check("input", self.inputs(), input_scale)?;
        check("output", self.outputs(), output_scale)?;
        let (n, m, p) = (self.n_states(), self.n_inputs(), self.n_outputs());
        let B = Mat::from_fn(n, m, |i, j| self.b()[(i, j)] * input_scale[j]);
        let C = Mat::from_fn(p, n, |i, j| self.c()[(i, j)] / output_scale[i]);
        let D = Mat::from_fn(p, m, |i, j| {
            self.d()[(i, j)] * input_scale[j] / output_scale[i]
        });
        StateSpace::with_names(
            self.a().clone(),
            B,
            C,
            D,
            self.states().to_vec(),
            self.inputs().to_vec(),
            self.outputs().to_vec(),
        )
    }
}

fn check(kind: &'static str, names: &[String], scale: &[f64]) -> Result<(), ModelError> {
    if scale.len() != names.len() {
        return Err(ModelError::NameCount {
            kind,
            given: scale.len(),
            expected: names.len(),
        });
    }
    for (name, &s) in names.iter().zip(scale) {
        if !(s.is_finite() && s > 0.0) {
            return Err(ModelError::BadScale {
                kind,
                name: name.clone(),
                value: s,
            });
        }
    }
    Ok(())
}
