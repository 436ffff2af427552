//! The D step: at the K step's new x, the D–G scalings of the repeated-real mixed bound
//! (full Hermitian D and G blocks) at every design frequency, by `mu::sweep`, warm-started
//! from the previous D step's centers. Where a search ends above what the K step's held
//! scalings prove at the new x, those scalings stand: both are certificates, so the
//! iteration's figure never rises because a search stalled.

use crate::linalg::CMat;
use crate::mu::scaling::HeldScaling;
use crate::mu::{BlockStructure, MuBounds, PeakInfo, SweepResult};
use crate::synthesis::dk::round::Round;
use crate::synthesis::plant::q::{q_on_grid, sweep_q};
use crate::synthesis::SynthesisError;

/// The D step at x: `warm` is the previous D step, `held` the scalings the K step held
/// (with the bounds they came from), if it held them at every design frequency.
pub fn d_step(
    round: &Round,
    x: &[f64],
    warm: Option<&SweepResult>,
    held: Option<&[(MuBounds, HeldScaling)]>,
) -> Result<SweepResult, SynthesisError> {
    let q = q_on_grid(&round.plant, round.structure, x, &round.columns)?;
    let blocks = &round.model.blocks;
    let mut d = sweep_q(round.grid, &q, blocks, &round.settings.mu, warm)?;
    if let Some(held) = held {
        keep_held(&mut d, held, &q, blocks)?;
    }
    Ok(d)
}

/// Replaces the D step's bound at every frequency where the K step's held scalings
/// (kept with the bounds they came from) prove less at the new x, and recomputes the peak.
fn keep_held(
    d: &mut SweepResult,
    held: &[(MuBounds, HeldScaling)],
    q: &[CMat],
    s: &BlockStructure,
) -> Result<(), SynthesisError> {
    if held.len() != q.len() {
        return Ok(());
    }
    for (k, (b0, h)) in held.iter().enumerate() {
        let beta = h.bound(&q[k])?.0.max(0.0).sqrt();
        if beta < d.bounds[k].upper {
            let b = &mut d.bounds[k];
            b.upper = beta;
            b.d = b0.d.clone();
            b.g = b0.g.as_ref().map(|_| h.g_scalings(s));
            b.center = None;
            b.mixed_bound = true;
            // `status.upper` is that of the search that produced the scalings now proving
            // `upper`: the held ones came from b0's
            b.status.upper = b0.status.upper;
            b.status.upper_mixed = b0.status.upper_mixed;
        }
    }
    let k = (0..d.bounds.len())
        .max_by(|&a, &b| d.bounds[a].upper.total_cmp(&d.bounds[b].upper))
        .unwrap_or(0);
    d.peak = PeakInfo {
        grid_index: k,
        omega_rad_s: d.omega_rad_s[k],
        bounds: d.bounds[k].clone(),
        refined: false,
    };
    Ok(())
}
