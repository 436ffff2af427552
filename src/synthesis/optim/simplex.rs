//! The Euclidean projection onto the probability simplex Δ = {p ∈ ℝᵐ : p ≥ 0, Σ p_i = 1},
//!
//!   P_Δ(v) = max(v − θ, 0),   θ the one number with Σ max(v_i − θ, 0) = 1,
//!
//! found by sorting v in decreasing order u₁ ≥ u₂ ≥ …: θ = (Σ_{i≤k} u_i − 1)/k for the
//! largest k with u_k > (Σ_{i≤k} u_i − 1)/k (Held, Wolfe & Crowder 1974; Duchi et al.
//! 2008). The minimax step's dual ([`super::minimax`]) lives on Δ, and the D–K dual matrix
//! ([`crate::synthesis::dk::gradient`]) on the spectraplex, whose projection is this one
//! applied to the eigenvalues.

/// P_Δ(v), the Euclidean projection of v onto the probability simplex.
pub fn project_simplex(v: &[f64]) -> Vec<f64> {
    let mut u = v.to_vec();
    u.sort_by(|a, b| b.total_cmp(a));
    let mut sum = 0.0;
    let mut theta = 0.0;
    for (i, &ui) in u.iter().enumerate() {
        sum += ui;
        let t = (sum - 1.0) / (i + 1) as f64;
        if ui - t > 0.0 {
            theta = t;
        }
    }
    v.iter().map(|&x| (x - theta).max(0.0)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn simplex_projection_is_onto_the_simplex() {
        let p = project_simplex(&[0.5, 2.0, -1.0]);
        assert!((p.iter().sum::<f64>() - 1.0).abs() < 1e-15);
        assert_eq!(p, vec![0.0, 1.0, 0.0]);
        let p = project_simplex(&[0.6, 0.6]);
        assert!((p[0] - 0.5).abs() < 1e-15 && (p[1] - 0.5).abs() < 1e-15);
    }
}
