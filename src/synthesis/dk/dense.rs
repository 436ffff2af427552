//! The dense check of the D–K iteration: real-μ peaks are sharp, so after convergence the
//! D–G bound at x is checked on a grid `dense_factor` times denser than the design grid,
//! and where some dense frequency's bound exceeds the design peak by more than
//! `growth_threshold`, the design grid grows there ([`grow_around`]).
//!
//! Scalings prove a bound anywhere (h(Q; D, G̃) ≥ μ̄² for every D, G̃), so the D–G search
//! runs only where a peak between design points can hide, and the answer is the one a
//! search at every dense frequency would give. A dense frequency is screened out, in turn:
//!
//! 1. where the held scalings of one of its two neighbouring design frequencies prove at
//!    most the threshold;
//! 2. where the optimal complex-D bound (G = 0, a cheaper search at the frequency itself)
//!    is at most the threshold, since the D–G bound is below it;
//! 3. of each run of frequencies left, the ends and every other one are searched; then
//!    each of the rest where the scalings found at its two searched neighbours (a tenth
//!    of a design interval away, they prove more) prove at most the threshold.

use crate::linalg::CMat;
use crate::mu::scaling::HeldScaling;
use crate::mu::{MixedSettings, MuBounds, MuSettings, SweepResult};
use crate::synthesis::controller::structure::TunableStructure;
use crate::synthesis::plant::design_model::DesignModel;
use crate::synthesis::plant::q::{q_on_grid, sweep_q};
use crate::synthesis::SynthesisError;
use rayon::prelude::*;

/// Two grid frequencies closer than this, relative, are one: the design and dense grids
/// are both log-spaced from the same ends, and their common points differ by rounding.
const SAME_FREQUENCY: f64 = 1e-12;

/// The index in `dense` of the highest D–G bound at x when some dense frequency's bound
/// exceeds `threshold`, else None. `design` is the D step at x on the design grid.
pub fn dense_peak_above(
    model: &DesignModel,
    structure: &TunableStructure,
    x: &[f64],
    design: &SweepResult,
    dense: &[f64],
    threshold: f64,
    mu: &MuSettings,
) -> Result<Option<usize>, SynthesisError> {
    let plant = model.plant_on(structure, dense)?;
    let check = DenseCheck {
        model,
        dense,
        q: q_on_grid(&plant, structure, x, &model.column_ranges())?,
        threshold,
    };
    let mut screened = check.screen_by_design_scalings(design)?;
    check.screen_by_complex_bound(&mut screened, mu)?;
    let first = check.first_pass(&screened);
    if first.is_empty() {
        return Ok(None);
    }
    let mut found = check.search(&first, mu)?;
    let second = check.second_pass(&screened, &found)?;
    found.extend(check.search(&second, mu)?);
    let (j, b) = found
        .iter()
        .max_by(|a, b| a.1.upper.total_cmp(&b.1.upper))
        .expect("at least one search");
    Ok((b.upper > threshold).then_some(*j))
}

/// Adds the dense frequency `j` and its two neighbours to the design grid (kept sorted,
/// without repeats).
pub fn grow_around(grid: &mut Vec<f64>, dense: &[f64], j: usize) {
    grid.extend_from_slice(&dense[j.saturating_sub(1)..=(j + 1).min(dense.len() - 1)]);
    grid.sort_by(|a, b| a.total_cmp(b));
    grid.dedup_by(|a, b| (*a - *b).abs() <= SAME_FREQUENCY * b.abs());
}

/// Q at x on the dense grid, and the threshold to decide.
struct DenseCheck<'a> {
    model: &'a DesignModel,
    dense: &'a [f64],
    q: Vec<CMat>,
    threshold: f64,
}

impl DenseCheck<'_> {
    /// Whether the held scalings `by` prove the bound at dense frequency j at most the
    /// threshold.
    fn proves_below(&self, by: [&HeldScaling; 2], j: usize) -> Result<bool, SynthesisError> {
        let mut proved = f64::INFINITY;
        for hs in by {
            proved = proved.min(hs.bound(&self.q[j])?.0);
        }
        Ok(proved.is_finite() && proved.max(0.0).sqrt() <= self.threshold)
    }

    /// Step 1: screened where the scalings of a neighbouring design frequency prove the
    /// threshold.
    fn screen_by_design_scalings(&self, design: &SweepResult) -> Result<Vec<bool>, SynthesisError> {
        let grid = &design.omega_rad_s;
        let held: Vec<HeldScaling> = design
            .bounds
            .iter()
            .map(|b| HeldScaling::of(b, &self.model.blocks))
            .collect();
        (0..self.dense.len())
            .into_par_iter()
            .map(|j| {
                let above = grid
                    .partition_point(|&w| w < self.dense[j])
                    .min(grid.len() - 1);
                self.proves_below([&held[above.saturating_sub(1)], &held[above]], j)
            })
            .collect()
    }

    /// Step 2: of the rest, screened where the optimal complex-D bound (the D–G bound with
    /// G = 0) is at most the threshold.
    fn screen_by_complex_bound(
        &self,
        screened: &mut [bool],
        mu: &MuSettings,
    ) -> Result<(), SynthesisError> {
        let complex_only = MuSettings {
            mixed: MixedSettings {
                enabled: false,
                ..mu.mixed
            },
            skip_lower: true,
            skip_complex: false,
            ..*mu
        };
        let left: Vec<usize> = (0..self.dense.len()).filter(|&j| !screened[j]).collect();
        for (j, b) in self.search(&left, &complex_only)? {
            screened[j] = b.upper <= self.threshold;
        }
        Ok(())
    }

    /// Step 3, first pass: the ends and every other frequency of each run of unscreened
    /// ones.
    fn first_pass(&self, screened: &[bool]) -> Vec<usize> {
        let n = self.dense.len();
        let mut run_position = vec![0usize; n];
        for j in 1..n {
            if !screened[j - 1] {
                run_position[j] = run_position[j - 1] + 1;
            }
        }
        let inner = |j: usize| j > 0 && j + 1 < n && !screened[j - 1] && !screened[j + 1];
        (0..n)
            .filter(|&j| !screened[j])
            .filter(|&j| !inner(j) || run_position[j] % 2 == 0)
            .collect()
    }

    /// Step 3, second pass: the other unscreened frequencies where the scalings found at
    /// their two searched neighbours do not prove the threshold.
    fn second_pass(
        &self,
        screened: &[bool],
        found: &[(usize, MuBounds)],
    ) -> Result<Vec<usize>, SynthesisError> {
        let mut at: Vec<Option<HeldScaling>> = vec![None; self.dense.len()];
        for (j, b) in found {
            at[*j] = Some(HeldScaling::of(b, &self.model.blocks));
        }
        let searched_at = |k: usize| at[k].as_ref().expect("a second-pass neighbour is searched");
        Ok((0..self.dense.len())
            .filter(|&j| !screened[j] && at[j].is_none())
            .collect::<Vec<_>>()
            .into_par_iter()
            .map(|j| {
                Ok((!self.proves_below([searched_at(j - 1), searched_at(j + 1)], j)?).then_some(j))
            })
            .collect::<Result<Vec<Option<usize>>, SynthesisError>>()?
            .into_iter()
            .flatten()
            .collect())
    }

    /// The bounds at the dense frequencies `js`, paired with them.
    fn search(
        &self,
        js: &[usize],
        mu: &MuSettings,
    ) -> Result<Vec<(usize, MuBounds)>, SynthesisError> {
        if js.is_empty() {
            return Ok(Vec::new());
        }
        let omega: Vec<f64> = js.iter().map(|&j| self.dense[j]).collect();
        let qs: Vec<CMat> = js.iter().map(|&j| self.q[j].clone()).collect();
        let ds = sweep_q(&omega, &qs, &self.model.blocks, mu, None)?;
        Ok(js.iter().copied().zip(ds.bounds).collect())
    }
}
