//! The cover: intervals with fixed scalings, from ω = 0 up to ω = ∞, each proved by the
//! interval test ([`super::interval`]), the union all of [0, ∞].
//!
//! The level starts at (1 + tol)·(the sweep's peak upper bound). ω = ∞ comes first: new
//! scalings for M(∞) = D_M, and the interval they prove down from ∞. Then a frontier f
//! walks up from 0; at each frontier
//!
//! 1. the sweep's scalings nearest f (the grid point at or below it and the next
//!    [`AxisSettings::grid_candidates`] above, each as the segment from its complex-D to
//!    its D–G scalings, [`FixedScalings::blend`]) are tested at the level with f as the
//!    centre; one that reaches [`AxisSettings::joint_below_rel`]·f beyond f is taken;
//! 2. otherwise new scalings are computed at f ([`mu_bounds`]). Where their bound b would
//!    lift the level ((1 + tol)·b above it: the frontier is climbing a peak the grid
//!    missed), the bound's peak between f and the next grid point is searched first
//!    (golden section), the level raised to the least β that scalings there prove and an
//!    interval proved there — one raise instead of a creep up the flank in steps of
//!    (1 + tol). The new scalings' segment is tested at the level: each needs
//!    β = (1 + tol)·b̄, b̄ the bound it proves at f beyond round-off
//!    ([`super::system::PointCheck::proved_bound`]: every β is verified with the margin,
//!    so a D–G bound that falls below μ by round-off, G̃ near its cap, does not pass);
//! 3. if the farthest so far is still narrow, one (D, G) is searched that holds the level
//!    at several frequencies from f on at once ([`super::joint`]): the D–G scalings
//!    optimal at one frequency lean on a large G and hold on a sliver where real μ lies far
//!    below the complex bound;
//! 4. if nothing makes headway (a real-μ peak, sharp between grid points, where each
//!    fixed G holds on a sliver), the local peak is searched if it was not yet, and then
//!    the level at f is raised by (1 + max(tol, 10⁻⁹))^(2^(k−1)) at the k-th stall, and
//!    after half the allowed raises to the least β any scalings at f prove (robstab's
//!    rule: max(peak, (1 + tol)·point bound)).
//!
//! The frontier then jumps to the farthest end of the proved intervals that contain it.
//! Headway means an end at least [`AxisSettings::min_step_rel`]·max(f, ω_min) beyond f.
//! The weak spot: where the bound is nearly flat at the level over a wide band, the
//! crossings of H cluster and their radii grow ([`super::rounding`]); the interval then
//! ends at the cluster and the cover splits there, counted as a fallback.

use std::time::Instant;

use crate::linalg::CMat;
use crate::mu::{mu_bounds, MuBounds, MuSettings, SweepResult, WarmStart};

use super::certificate::{
    AxisCertificate, AxisInterval, AxisLower, ComplexRows, Fallback, FallbackKind, Fallbacks,
    LevelRaise,
};
use super::interval::{interval_around, Centre, Interval, IntervalTest, Verdict};
use super::joint::{joint_scalings, JointSettings};
use super::scalings::FixedScalings;
use super::system::{AxisSystem, ScaledLoop};
use super::AxisError;

/// Settings of the cover, with documented defaults.
#[derive(Debug, Clone, PartialEq)]
pub struct AxisSettings {
    /// Each level lies this much (relative) above the bound it must exceed (default 1e-3):
    /// the gap that keeps Φ ≺ 0 a margin away from singular, so that intervals are wide.
    pub level_tol: f64,
    /// Intervals proved at most (default 2000).
    pub max_intervals: usize,
    /// Sweep scalings tried above the frontier, beside the one at or below it (default 3).
    pub grid_candidates: usize,
    /// Headway below this times max(f, ω_min) is a stall (default 1e-6).
    pub min_step_rel: f64,
    /// μ solves of one peak search (default 60: a golden section narrows the bracket to
    /// 0.618⁶⁰ ≈ 3e-13 of its width, enough for a real-μ spike between grid points).
    pub peak_search_evaluations: usize,
    /// Level raises at one stalled frontier (and at a peak) at most (default 12: the last
    /// by (1 + tol)^(2^11), a factor 7.7 at the default tol).
    pub max_stall_raises: usize,
    /// An interval reaching less than this times max(f, ω_min) beyond the frontier is
    /// narrow: the cover then tries joint scalings (default 0.02).
    pub joint_below_rel: f64,
    /// Settings of the joint scalings ([`super::joint`]).
    pub joint: JointSettings,
    /// Settings of the μ solves of new scalings.
    pub mu: MuSettings,
}

impl Default for AxisSettings {
    fn default() -> Self {
        Self {
            level_tol: 1e-3,
            max_intervals: 2000,
            grid_candidates: 3,
            min_step_rel: 1e-6,
            peak_search_evaluations: 60,
            max_stall_raises: 12,
            joint_below_rel: 0.02,
            joint: JointSettings::default(),
            mu: MuSettings::default(),
        }
    }
}

impl AxisSettings {
    pub fn validate(&self) -> Result<(), AxisError> {
        let bad = |field: &'static str, reason: &str| {
            Err(AxisError::Settings {
                field,
                reason: reason.to_string(),
            })
        };
        if !(self.level_tol.is_finite() && self.level_tol > 0.0 && self.level_tol < 1.0) {
            return bad("level_tol", "must lie in (0, 1)");
        }
        if self.max_intervals == 0 {
            return bad("max_intervals", "must be at least 1");
        }
        if !(self.min_step_rel.is_finite() && self.min_step_rel > 0.0 && self.min_step_rel < 1.0) {
            return bad("min_step_rel", "must lie in (0, 1)");
        }
        if !(self.joint_below_rel.is_finite() && self.joint_below_rel >= 0.0) {
            return bad("joint_below_rel", "must be finite and ≥ 0");
        }
        self.joint.validate()?;
        if self.peak_search_evaluations < 2 {
            return bad("peak_search_evaluations", "must be at least 2");
        }
        self.mu.validate()?;
        Ok(())
    }
}

/// A proved interval with what proved it.
struct Proved {
    interval: Interval,
    centre: Centre,
    beta: f64,
    scalings: FixedScalings,
    /// The D–G scalings computed at the centre read a bound they could not prove beyond
    /// round-off ([`FallbackKind::DgRoundOff`]).
    dg_lost: bool,
}

struct Cover<'a> {
    system: &'a AxisSystem,
    st: &'a AxisSettings,
    /// The sweep's frequencies and bounds (grid and refined peak), increasing ω.
    grid: Vec<(f64, &'a MuBounds)>,
    /// Their scalings to try ([`Cover::family`]), built on first use.
    grid_scalings: Vec<Option<Vec<FixedScalings>>>,
    level: f64,
    proved: Vec<Proved>,
    fallbacks: Fallbacks,
    level_raises: Vec<LevelRaise>,
    lower: (f64, Option<f64>, Option<CMat>),
    mu_solves: usize,
    tests: usize,
    joint_solves: usize,
    omega_floor: f64,
    /// The bounds last computed at a frontier, kept while it stalls.
    at_frontier: Option<(f64, MuBounds)>,
    /// The frontier that stalled last and how often.
    stalled: Option<(f64, usize)>,
    /// The frontier whose local peak was searched last.
    searched: Option<f64>,
}

/// Sup over [0, ∞] of μ(M(jω)) bounded by a cover of fixed-scaling intervals, started from
/// the scalings of `sweep` (a sweep of the same M over any grid).
pub fn axis_certificate(
    system: &AxisSystem,
    sweep: &SweepResult,
    settings: &AxisSettings,
) -> Result<AxisCertificate, AxisError> {
    let t0 = Instant::now();
    settings.validate()?;
    let s = system.structure();
    let mut grid: Vec<(f64, &MuBounds)> = sweep
        .omega_rad_s
        .iter()
        .copied()
        .zip(&sweep.bounds)
        .chain(std::iter::once((
            sweep.peak.omega_rad_s,
            &sweep.peak.bounds,
        )))
        .filter(|(w, _)| w.is_finite() && *w >= 0.0)
        .collect();
    for (_, b) in &grid {
        b.d.check(s)?;
    }
    grid.sort_by(|a, b| a.0.total_cmp(&b.0));
    grid.dedup_by(|a, b| a.0 == b.0);
    let peak = grid.iter().map(|(_, b)| b.upper).fold(0.0, f64::max);
    let (mut lower, mut lower_at, mut lower_delta) = (0.0, None, None);
    for (w, b) in &grid {
        if b.lower > lower {
            (lower, lower_at, lower_delta) = (b.lower, Some(*w), b.perturbation.clone());
        }
    }
    let omega_floor = grid.iter().map(|g| g.0).find(|&w| w > 0.0).unwrap_or(1.0);
    let n = grid.len();
    let mut c = Cover {
        system,
        st: settings,
        grid,
        grid_scalings: vec![None; n],
        level: (1.0 + settings.level_tol) * peak,
        proved: Vec::new(),
        fallbacks: Fallbacks::default(),
        level_raises: Vec::new(),
        lower: (lower, lower_at, lower_delta),
        mu_solves: 0,
        tests: 0,
        joint_solves: 0,
        omega_floor,
        at_frontier: None,
        stalled: None,
        searched: None,
    };
    if c.level == 0.0 {
        c.level = zero_level_floor(system, &c.grid, settings.level_tol);
    }
    c.prove_infinity()?;
    let chain = c.walk()?;
    let intervals: Vec<AxisInterval> = chain
        .iter()
        .map(|&(k, lo, hi)| {
            let p = &c.proved[k];
            AxisInterval {
                omega_lo_rad_s: lo,
                omega_hi_rad_s: hi,
                beta: p.beta,
                d: p.scalings.d.clone(),
                g: p.scalings.g.clone(),
                centre_rad_s: match p.centre {
                    Centre::Finite(w) => Some(w),
                    Centre::Infinity => None,
                },
                proved_lo_rad_s: p.interval.lo_rad_s,
                proved_hi_rad_s: p.interval.hi_rad_s,
            }
        })
        .collect();
    let upper = intervals.iter().map(|i| i.beta).fold(0.0, f64::max);
    Ok(AxisCertificate {
        upper,
        intervals,
        fallbacks: c.fallbacks,
        lower: AxisLower {
            value: c.lower.0,
            omega_rad_s: c.lower.1,
            perturbation: c.lower.2.as_ref().map(ComplexRows::of),
        },
        level_raises: c.level_raises,
        mu_solves: c.mu_solves,
        interval_tests: c.tests,
        joint_solves: c.joint_solves,
        solve_time_s: t0.elapsed().as_secs_f64(),
    })
}

/// A level for an M whose sweep bounds are all 0 (μ = 0 proved at every grid point): tol
/// times the largest σ̄ of M met on the grid, at ω = 0 and at ∞, or tol itself for an M
/// that vanishes there. A positive level keeps the Hamiltonian finite; the cover raises it
/// where μ is not 0.
fn zero_level_floor(system: &AxisSystem, grid: &[(f64, &MuBounds)], tol: f64) -> f64 {
    let s0 = crate::linalg::sigma_max(system.response(0.0).as_ref()).unwrap_or(0.0);
    let s_inf = crate::linalg::sigma_max(system.feedthrough().as_ref()).unwrap_or(0.0);
    let top = grid
        .iter()
        .map(|g| g.1.sigma_max)
        .fold(s0.max(s_inf), f64::max);
    if top > 0.0 {
        tol * top
    } else {
        tol
    }
}

impl Cover<'_> {
    fn m_at(&self, c: Centre) -> CMat {
        match c {
            Centre::Finite(w) => self.system.response(w),
            Centre::Infinity => self.system.feedthrough().clone(),
        }
    }

    /// The warm start from the grid point nearest `c` in ln ω.
    fn warm_for(&self, c: Centre) -> Option<WarmStart> {
        let near = match c {
            Centre::Infinity => self.grid.last(),
            Centre::Finite(w) => self.grid.iter().min_by(|a, b| {
                let d = |x: f64| {
                    (x.max(f64::MIN_POSITIVE) / w.max(f64::MIN_POSITIVE))
                        .ln()
                        .abs()
                };
                d(a.0).total_cmp(&d(b.0))
            }),
        };
        near.map(|(_, b)| WarmStart::from(*b))
    }

    /// All bounds at `c`, keeping the best lower bound.
    fn solve(&mut self, c: Centre) -> Result<MuBounds, AxisError> {
        let q = self.m_at(c);
        let warm = self.warm_for(c);
        let b = mu_bounds(
            q.as_ref(),
            self.system.structure(),
            &self.st.mu,
            warm.as_ref(),
        )?;
        self.mu_solves += 1;
        if b.lower > self.lower.0 {
            let at = match c {
                Centre::Finite(w) => Some(w),
                Centre::Infinity => None,
            };
            self.lower = (b.lower, at, b.perturbation.clone());
        }
        Ok(b)
    }

    fn test(
        &mut self,
        sc: &FixedScalings,
        beta: f64,
        c: Centre,
    ) -> Result<IntervalTest, AxisError> {
        self.tests += 1;
        interval_around(&ScaledLoop::new(self.system, sc), beta, c)
    }

    fn raise_to(&mut self, beta: f64, c: Centre) {
        if beta > self.level {
            self.level_raises.push(LevelRaise {
                omega_rad_s: omega_of(c),
                from: self.level,
                to: beta,
            });
            self.level = beta;
        }
    }

    /// The scalings of `b` to try: on the segment from its optimal complex-D scalings to
    /// its D–G ones ([`FixedScalings::blend`]) at the points [`BLEND`], or its D alone
    /// where it has no G.
    fn family(&self, b: &MuBounds) -> Vec<FixedScalings> {
        let s = self.system.structure();
        match &b.g {
            Some(g) => BLEND
                .iter()
                .filter_map(|&t| FixedScalings::blend(s, &b.d_complex, &b.d, g, t).ok())
                .collect(),
            None => FixedScalings::new(s, &b.d, None).into_iter().collect(),
        }
    }

    /// An interval around `c` from the bounds `b` computed there. Each scaling of
    /// [`Self::family`] needs β = max(`floor`, (1 + tol)·the bound it proves at `c` beyond
    /// round-off); at the least such β, those that need no more are tested and the one
    /// that reaches farthest is kept, else the next β is tried, up to `cap`.
    fn prove_from_bounds(
        &mut self,
        b: &MuBounds,
        c: Centre,
        floor: f64,
        cap: Option<f64>,
    ) -> Result<Option<Proved>, AxisError> {
        let tol = self.st.level_tol;
        let mut tries: Vec<(f64, FixedScalings)> = Vec::new();
        let mut dg_lost = false;
        for (k, sc) in self.family(b).into_iter().enumerate() {
            let point = ScaledLoop::new(self.system, &sc).point(omega_of(c))?;
            let proved = point.proved_bound()?;
            if k == 0 && b.g.is_some() && proved > (1.0 + tol) * point.bound() {
                dg_lost = true;
            }
            tries.push((floor.max((1.0 + tol) * proved), sc));
        }
        let mut betas: Vec<f64> = tries
            .iter()
            .map(|t| t.0)
            .filter(|&b| cap.is_none_or(|c| b <= c))
            .collect();
        betas.sort_by(f64::total_cmp);
        betas.dedup();
        for beta in betas {
            let mut best: Option<Proved> = None;
            for (need, sc) in &tries {
                if *need > beta {
                    continue;
                }
                if let Verdict::Proved(iv) = self.test(sc, beta, c)?.verdict {
                    if best
                        .as_ref()
                        .is_none_or(|p| reaches_beyond(&iv, &p.interval))
                    {
                        best = Some(Proved {
                            interval: iv,
                            centre: c,
                            beta,
                            scalings: sc.clone(),
                            dg_lost: false,
                        });
                    }
                }
            }
            if let Some(mut p) = best {
                p.dg_lost = dg_lost;
                return Ok(Some(p));
            }
        }
        Ok(None)
    }

    /// The interval at ω = ∞, from new scalings for D_M.
    fn prove_infinity(&mut self) -> Result<(), AxisError> {
        let b = self.solve(Centre::Infinity)?;
        for k in 0..=self.st.max_stall_raises {
            let floor = self.level * raise_factor(self.st.level_tol, k);
            if let Some(p) = self.prove_from_bounds(&b, Centre::Infinity, floor, None)? {
                if k > 0 {
                    self.stall_raise(None, p.beta);
                }
                self.raise_to(p.beta, Centre::Infinity);
                self.proved.push(p);
                return Ok(());
            }
        }
        Err(AxisError::Incomplete {
            frontier_rad_s: f64::INFINITY,
            intervals: 0,
            why: "no scalings prove a level at ω = ∞",
            setting: "max_stall_raises",
        })
    }

    fn stall_raise(&mut self, at: Option<f64>, beta: f64) {
        self.fallbacks.push(Fallback {
            omega_rad_s: at,
            kind: FallbackKind::StallRaise,
            beta,
        });
    }

    /// The frontier's walk from 0 to ∞: the chain of (proved interval, from, to).
    fn walk(&mut self) -> Result<Vec<(usize, f64, Option<f64>)>, AxisError> {
        let mut chain = Vec::new();
        let mut f = 0.0;
        loop {
            while let Some((k, hi)) = self.farthest_containing(f) {
                chain.push((k, f, hi));
                match hi {
                    None => return Ok(chain),
                    Some(h) => f = h,
                }
            }
            if self.proved.len() >= self.st.max_intervals {
                return Err(AxisError::Incomplete {
                    frontier_rad_s: f,
                    intervals: self.proved.len(),
                    why: "the interval limit was reached",
                    setting: "max_intervals",
                });
            }
            self.step(f)?;
        }
    }

    /// The proved interval containing f that reaches farthest beyond it.
    fn farthest_containing(&self, f: f64) -> Option<(usize, Option<f64>)> {
        let mut best: Option<(usize, Option<f64>)> = None;
        for (k, p) in self.proved.iter().enumerate() {
            let iv = &p.interval;
            if !(iv.contains(f) && iv.hi_rad_s.is_none_or(|h| h > f)) {
                continue;
            }
            let better = match (best, iv.hi_rad_s) {
                (None, _) => true,
                (Some((_, None)), _) => false,
                (Some(_), None) => true,
                (Some((_, Some(b))), Some(h)) => h > b,
            };
            if better {
                best = Some((k, iv.hi_rad_s));
            }
        }
        best
    }

    fn headway(&self, f: f64, iv: &Interval) -> bool {
        let step = self.st.min_step_rel * f.max(self.omega_floor);
        iv.hi_rad_s.is_none_or(|h| h - f >= step)
    }

    fn accept(&mut self, p: Proved) {
        if p.dg_lost {
            self.fallbacks.push(Fallback {
                omega_rad_s: omega_of(p.centre),
                kind: FallbackKind::DgRoundOff,
                beta: p.beta,
            });
        }
        if p.interval.ill_conditioned_end {
            self.fallbacks.push(Fallback {
                omega_rad_s: p.interval.hi_rad_s,
                kind: FallbackKind::ClusteredCrossing,
                beta: p.beta,
            });
        }
        self.proved.push(p);
    }

    /// Indices of the sweep's scalings tried at frontier f.
    fn candidates(&self, f: f64) -> std::ops::Range<usize> {
        let above = self.grid.partition_point(|g| g.0 <= f);
        above.saturating_sub(1)..(above + self.st.grid_candidates).min(self.grid.len())
    }

    /// The family of the sweep's scalings at grid index `j`, built on first use.
    fn grid_family(&mut self, j: usize) -> Vec<FixedScalings> {
        if self.grid_scalings[j].is_none() {
            let fam = self.family(self.grid[j].1);
            self.grid_scalings[j] = Some(fam);
        }
        self.grid_scalings[j].clone().unwrap_or_default()
    }

    /// One step at frontier f (see the module doc).
    fn step(&mut self, f: f64) -> Result<(), AxisError> {
        let c = Centre::Finite(f);
        // 1. the sweep's scalings
        let mut grid_best: Option<Proved> = None;
        for j in self.candidates(f) {
            let level = self.level;
            for sc in self.grid_family(j) {
                if let Verdict::Proved(iv) = self.test(&sc, level, c)?.verdict {
                    let better = grid_best
                        .as_ref()
                        .is_none_or(|b| reaches_beyond(&iv, &b.interval));
                    if better {
                        grid_best = Some(Proved {
                            interval: iv,
                            centre: c,
                            beta: level,
                            scalings: sc,
                            dg_lost: false,
                        });
                    }
                }
            }
        }
        if let Some(p) = grid_best.take_if(|p| self.wide(f, &p.interval)) {
            self.accept(p);
            return Ok(());
        }
        // 2. new scalings at f; where their bound would lift the level, the local peak first
        let b = match self.at_frontier.take() {
            Some((w, b)) if w == f => b,
            _ => self.solve(c)?,
        };
        let stalls = match self.stalled {
            Some((w, k)) if w == f => k,
            _ => 0,
        };
        if self.searched != Some(f) && (1.0 + self.st.level_tol) * b.upper > self.level {
            self.searched = Some(f);
            self.peak_search(f, &b)?;
            self.at_frontier = Some((f, b));
            return Ok(());
        }
        let floor = self.level * raise_factor(self.st.level_tol, stalls.saturating_sub(1));
        // at this level only, until the frontier has stalled through half the raises: then
        // at the least β any of these scalings proves (robstab's rule)
        let cap = (stalls <= self.st.max_stall_raises / 2).then_some(floor);
        let found = self.prove_from_bounds(&b, c, floor, cap)?;
        let mut pick = match (grid_best, found) {
            (Some(g), Some(p)) if !reaches_beyond(&p.interval, &g.interval) => Some(g),
            (g, None) => g,
            (_, p) => p,
        };
        // 3. narrow: scalings that hold the level at several frequencies at once
        if pick.as_ref().is_none_or(|p| !self.wide(f, &p.interval)) {
            let mut starts = self.family(&b);
            starts.extend(pick.as_ref().map(|p| p.scalings.clone()));
            if let Some(p) = self.prove_jointly(f, floor, &starts)? {
                if pick
                    .as_ref()
                    .is_none_or(|q| reaches_beyond(&p.interval, &q.interval))
                {
                    pick = Some(p);
                }
            }
        }
        if let Some(p) = pick.filter(|p| self.headway(f, &p.interval)) {
            if stalls > 1 {
                self.stall_raise(Some(f), p.beta);
            }
            self.raise_to(p.beta, c);
            self.accept(p);
            return Ok(());
        }
        // 4. a stall: the local peak, then raises
        self.stalled = Some((f, stalls + 1));
        if self.searched != Some(f) {
            self.searched = Some(f);
            self.peak_search(f, &b)?;
        } else if stalls > self.st.max_stall_raises {
            return Err(AxisError::Incomplete {
                frontier_rad_s: f,
                intervals: self.proved.len(),
                why: "raising the level did not move the frontier",
                setting: "max_stall_raises",
            });
        }
        self.at_frontier = Some((f, b));
        Ok(())
    }

    /// Whether an interval from f reaches at least [`AxisSettings::joint_below_rel`]·
    /// max(f, ω_min) beyond it (or to ∞).
    fn wide(&self, f: f64, iv: &Interval) -> bool {
        let step = self.st.joint_below_rel * f.max(self.omega_floor);
        iv.hi_rad_s.is_none_or(|h| h - f >= step)
    }

    /// An interval from f proved at `beta` by joint scalings ([`super::joint`]) at
    /// frequencies spread from f to the next grid point (at most a factor [`JOINT_SPAN`]
    /// above f), started from whichever of `starts` bounds them lowest; the span is halved
    /// (in ln ω) while the search finds none or their interval does not reach the span's
    /// first point beyond f.
    fn prove_jointly(
        &mut self,
        f: f64,
        beta: f64,
        starts: &[FixedScalings],
    ) -> Result<Option<Proved>, AxisError> {
        let s = self.system.structure();
        let next = self
            .grid
            .iter()
            .map(|g| g.0)
            .find(|&w| w > f * (1.0 + self.st.min_step_rel) && w > f);
        let top = f.max(self.omega_floor) * JOINT_SPAN;
        let mut hi = next.map_or(top, |w| w.min(top));
        let k = self.st.joint.points;
        for _ in 0..JOINT_HALVINGS {
            let ws: Vec<f64> = (0..k)
                .map(|i| {
                    let t = i as f64 / (k - 1) as f64;
                    if f > 0.0 {
                        f * (hi / f).powf(t)
                    } else {
                        hi * t
                    }
                })
                .collect();
            let qs: Vec<CMat> = ws.iter().map(|&w| self.system.response(w)).collect();
            self.joint_solves += 1;
            // from the candidate whose bound is lowest over these frequencies
            let mut start: Option<(f64, &FixedScalings)> = None;
            for sc in starts {
                let worst = qs
                    .iter()
                    .map(|q| {
                        let n = sc.scale(q.as_ref());
                        let l = super::system::dg_matrix(n.as_ref(), &sc.g_tilde);
                        crate::linalg::kernels::herm_max(l.as_ref()).map(|v| v.0)
                    })
                    .try_fold(f64::NEG_INFINITY, |a, v| v.map(|v| a.max(v)))?;
                if start.is_none_or(|(w, _)| worst < w) {
                    start = Some((worst, sc));
                }
            }
            let Some((_, start)) = start else {
                return Ok(None);
            };
            let js = joint_scalings(&qs, s, beta, &start.d, start.g.as_ref(), &self.st.joint)?;
            if let Some((d, g)) = js {
                if let Ok(sc) = FixedScalings::new(s, &d, g.as_ref()) {
                    let c = Centre::Finite(f);
                    if let Verdict::Proved(iv) = self.test(&sc, beta, c)?.verdict {
                        if iv.hi_rad_s.is_none_or(|h| h >= ws[1]) {
                            return Ok(Some(Proved {
                                interval: iv,
                                centre: c,
                                beta,
                                scalings: sc,
                                dg_lost: false,
                            }));
                        }
                    }
                }
            }
            hi = if f > 0.0 { (f * hi).sqrt() } else { 0.5 * hi };
        }
        Ok(None)
    }

    /// The bound's peak between f (bounds `at_f`) and the next grid point beyond it (golden
    /// section, in ln ω where f > 0), the level raised to it and an interval proved there.
    fn peak_search(&mut self, f: f64, at_f: &MuBounds) -> Result<(), AxisError> {
        let next = self
            .grid
            .iter()
            .map(|g| g.0)
            .find(|&w| w > f * (1.0 + self.st.min_step_rel) && w > f);
        let b_end = next.unwrap_or(2.0 * f.max(self.omega_floor));
        let log = f > 0.0;
        let (to, from): (Map, Map) = if log {
            (f64::ln, f64::exp)
        } else {
            (|x| x, |x| x)
        };
        let (mut a, mut b) = (to(f), to(b_end));
        let ratio = 0.5 * (5.0_f64.sqrt() - 1.0);
        let mut best: Option<(f64, MuBounds)> = Some((f, at_f.clone()));
        let mut eval = |me: &mut Self, x: f64| -> Result<f64, AxisError> {
            let w = from(x);
            let bw = me.solve(Centre::Finite(w))?;
            let u = bw.upper;
            if best.as_ref().is_none_or(|(_, bb)| u > bb.upper) {
                best = Some((w, bw));
            }
            Ok(u)
        };
        let mut x1 = b - ratio * (b - a);
        let mut x2 = a + ratio * (b - a);
        let mut f1 = eval(self, x1)?;
        let mut f2 = eval(self, x2)?;
        for _ in 2..self.st.peak_search_evaluations {
            if f1 < f2 {
                a = x1;
                (x1, f1) = (x2, f2);
                x2 = a + ratio * (b - a);
                f2 = eval(self, x2)?;
            } else {
                b = x2;
                (x2, f2) = (x1, f1);
                x1 = b - ratio * (b - a);
                f1 = eval(self, x1)?;
            }
        }
        let Some((w, bw)) = best else { return Ok(()) };
        let c = Centre::Finite(w);
        // a peak below the level asks for nothing (the frontier stalled for another
        // reason); above it, the level rises to the least β that scalings at the peak prove
        // beyond round-off (robstab's rule: max(peak, (1 + tol)·point bound))
        if (1.0 + self.st.level_tol) * bw.upper <= self.level {
            return Ok(());
        }
        for k in 0..=self.st.max_stall_raises {
            let floor = self.level * raise_factor(self.st.level_tol, k);
            if let Some(p) = self.prove_from_bounds(&bw, c, floor, None)? {
                self.fallbacks.push(Fallback {
                    omega_rad_s: Some(w),
                    kind: FallbackKind::PeakSearch,
                    beta: p.beta,
                });
                self.raise_to(p.beta, c);
                self.accept(p);
                break;
            }
        }
        Ok(())
    }
}

/// Where on the segment from the optimal complex-D scalings (t = 0) to the D–G ones
/// (t = 1) scalings are tried: the D–G optimum first, then halving towards G = 0. Where
/// the complex bound exceeds the level only a little, the scalings that hold widest lie
/// just above the least t that proves it, often a few per cent of the way.
const BLEND: [f64; 8] = [1.0, 0.5, 0.25, 0.125, 0.0625, 0.03125, 0.015625, 0.0];

/// The joint scalings aim at most this factor above the frontier.
const JOINT_SPAN: f64 = 1.5;

/// Halvings of the joint scalings' span before the cover gives up on them at a frontier.
const JOINT_HALVINGS: usize = 4;

/// A change of the frequency variable.
type Map = fn(f64) -> f64;

fn omega_of(c: Centre) -> Option<f64> {
    match c {
        Centre::Finite(w) => Some(w),
        Centre::Infinity => None,
    }
}

/// The relative step of the level raises is at least this, also for a tiny `level_tol`:
/// a level within round-off of a peak needs a gap of about √u relative before the
/// crossing pair there separates from its cluster ([`super::rounding`]).
const RAISE_STEP_FLOOR: f64 = 1e-9;

/// (1 + max(tol, [`RAISE_STEP_FLOOR`]))^(2^(k − 1)): the level factor of the k-th raise
/// (1 for k = 0).
fn raise_factor(tol: f64, k: usize) -> f64 {
    if k == 0 {
        1.0
    } else {
        (1.0 + tol.max(RAISE_STEP_FLOOR)).powf(2f64.powi(k as i32 - 1))
    }
}

/// Whether `a` reaches beyond `b` (ω = ∞ beyond everything).
fn reaches_beyond(a: &Interval, b: &Interval) -> bool {
    match (a.hi_rad_s, b.hi_rad_s) {
        (_, None) => false,
        (None, Some(_)) => true,
        (Some(x), Some(y)) => x > y,
    }
}
