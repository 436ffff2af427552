//! Accelerated projected gradient (FISTA; Beck & Teboulle 2009) for min f(w) over a
//! closed convex set C with ∇f Lipschitz with constant L:
//!
//!   w_{k+1} = P_C(y_k − ∇f(y_k)/L),   t_{k+1} = (1 + √(1 + 4 t_k²))/2,
//!   y_{k+1} = w_{k+1} + (t_k − 1)/t_{k+1} · (w_{k+1} − w_k),   y₀ = w₀, t₀ = 1.
//!
//! A fixed point of the step from w itself (t = 1) is the minimizer; one from the
//! extrapolated y is not (momentum can carry y past a face of C and the projection back
//! onto w), so there the momentum restarts from w.
//!
//! - A. Beck, M. Teboulle, "A fast iterative shrinkage-thresholding algorithm for linear
//!   inverse problems", SIAM J. Imaging Sciences 2 (2009) 183–202.

/// How [`minimize_projected`] runs.
#[derive(Debug, Clone, Copy)]
pub struct Fista {
    /// L, the step being 1/L (at least the Lipschitz constant of ∇f)
    pub lipschitz: f64,
    /// steps at most (a restart counts as one)
    pub iterations: usize,
    /// stop (or restart the momentum) when a step moves w by less than this in the
    /// 1-norm; `None`: always take `iterations` steps
    pub fixed_point_tolerance: Option<f64>,
}

/// min f over C from `w0` (in C): `gradient(y)` is ∇f(y), `project(v)` is P_C(v).
pub fn minimize_projected(
    w0: Vec<f64>,
    settings: &Fista,
    mut gradient: impl FnMut(&[f64]) -> Vec<f64>,
    mut project: impl FnMut(&[f64]) -> Vec<f64>,
) -> Vec<f64> {
    let mut w = w0;
    let mut y = w.clone();
    let mut t: f64 = 1.0;
    for _ in 0..settings.iterations {
        let g = gradient(&y);
        let step: Vec<f64> = y
            .iter()
            .zip(&g)
            .map(|(a, g)| a - g / settings.lipschitz)
            .collect();
        let next = project(&step);
        let t_next = 0.5 * (1.0 + (1.0 + 4.0 * t * t).sqrt());
        if let Some(tolerance) = settings.fixed_point_tolerance {
            let change: f64 = next.iter().zip(&w).map(|(a, b)| (a - b).abs()).sum();
            if change < tolerance {
                if t == 1.0 {
                    break;
                }
                y = w.clone();
                t = 1.0;
                continue;
            }
        }
        y = next
            .iter()
            .zip(&w)
            .map(|(a, b)| a + (t - 1.0) / t_next * (a - b))
            .collect();
        w = next;
        t = t_next;
    }
    w
}
