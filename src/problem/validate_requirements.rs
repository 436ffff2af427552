//! Validation of `[[design.requirements]]`: [`RawRequirement`] → [`RequirementSpec`].
//! Every failure is an [`InputError`] at the span of the offending value, with a field
//! path such as `design.requirements[2].settling_time_s` (1-based) and what would be
//! valid: a known kind, signals that exist (a step's output and a coupling's reference
//! tracked by some structure), times > 0, percentages and peaks ≥ 0, a gain margin > 0 dB,
//! a band with 0 ≤ lo < hi, dampings in [0, 1], decay rates ≥ 0, a margin > 0, names
//! unique, and no field that does not belong to the kind.

use super::design::StructureSpec;
use super::fields::{check_identifier, list};
use super::location::{InputError, Source};
use super::requirements::{
    CouplingTargets, LoopPoint, Over, RequirementKind, RequirementSpec, StepTargets,
    DEFAULT_ROBUST_STABILITY_MARGIN,
};
use super::schema::RawRequirement;
use super::Signal;
use toml::Spanned;

type R<T> = Result<T, InputError>;

/// The kinds, as the file spells them.
const KINDS: &str = "\"step\", \"coupling\", \"disk_margin\", \"poles\", \"robust_stability\"";

/// Validates the requirement tables; with any requirement and none of kind
/// `robust_stability`, robust stability with margin 1.0 is added last.
pub(super) fn requirements(
    src: &Source<'_>,
    raw: Option<&Spanned<Vec<Spanned<RawRequirement>>>>,
    outputs: &[Signal],
    structures: &[StructureSpec],
) -> R<Vec<RequirementSpec>> {
    let Some(raw) = raw else {
        return Ok(Vec::new());
    };
    let v = Validator {
        src,
        outputs,
        structures,
    };
    let mut out: Vec<RequirementSpec> = Vec::new();
    for (k, r) in raw.get_ref().iter().enumerate() {
        let f = format!("design.requirements[{}]", k + 1);
        let spec = v.requirement(&f, r)?;
        if let Some(prev) = out.iter().find(|p| p.name == spec.name) {
            let at = r.get_ref().name.as_ref().expect("validated").span();
            return Err(src.error(
                at,
                format!("{f}.name"),
                format!(
                    "requirement `{}` is stated twice (first at line {}); requirement names must be unique",
                    spec.name, prev.line
                ),
            ));
        }
        out.push(spec);
    }
    let stability = |s: &RequirementSpec| matches!(s.kind, RequirementKind::RobustStability { .. });
    if !out.is_empty() && !out.iter().any(stability) {
        out.push(RequirementSpec {
            name: "robust_stability".into(),
            kind: RequirementKind::RobustStability {
                margin: DEFAULT_ROBUST_STABILITY_MARGIN,
            },
            over: Over::Box,
            hard: true,
            line: 0,
        });
    }
    Ok(out)
}

struct Validator<'s, 'a> {
    src: &'s Source<'a>,
    outputs: &'s [Signal],
    structures: &'s [StructureSpec],
}

/// The fields every kind has.
const COMMON: &[&str] = &["name", "kind", "over", "hard"];

impl Validator<'_, '_> {
    fn err(
        &self,
        span: std::ops::Range<usize>,
        field: String,
        msg: impl Into<String>,
    ) -> InputError {
        self.src.error(span, field, msg)
    }

    fn requirement(&self, f: &str, r: &Spanned<RawRequirement>) -> R<RequirementSpec> {
        let raw = r.get_ref();
        let Some(name) = &raw.name else {
            return Err(self.err(
                r.span(),
                format!("{f}.name"),
                "a requirement needs a `name` (for example name = \"alpha_step\"), used in the reports",
            ));
        };
        check_identifier(self.src, name, &format!("{f}.name"), "requirement name")?;
        let Some(kind) = &raw.kind else {
            return Err(self.err(
                name.span(),
                format!("{f}.kind"),
                format!("a requirement needs a `kind`: one of {KINDS}"),
            ));
        };
        let k = kind.get_ref().as_str();
        let own: &[&str] = match k {
            "step" => &[
                "output",
                "rise_time_s",
                "settling_time_s",
                "overshoot_percent",
                "undershoot_percent",
            ],
            "coupling" => &["reference", "output", "peak", "back_within"],
            "disk_margin" => &["at", "loops", "gain_margin_db"],
            "poles" => &["band_rad_s", "min_damping", "min_decay_rad_s"],
            "robust_stability" => &["margin"],
            other => {
                return Err(self.err(
                    kind.span(),
                    format!("{f}.kind"),
                    format!("unknown requirement kind \"{other}\"; valid kinds are: {KINDS}"),
                ))
            }
        };
        self.only(f, k, raw, own)?;
        let at = |field: &str| format!("{f}.{field}");
        let kind_spec = match k {
            "step" => {
                let output = self.tracked_output(f, "output", name, raw.output.as_ref())?;
                let t = StepTargets {
                    output,
                    rise_time_s: self.positive(&at("rise_time_s"), raw.rise_time_s.as_ref(), "a rise time (10 → 90 % of the reference) in s")?,
                    settling_time_s: self.positive(&at("settling_time_s"), raw.settling_time_s.as_ref(), "a settling time (within ±5 % of the reference from then on) in s")?,
                    overshoot_percent: self.non_negative(&at("overshoot_percent"), raw.overshoot_percent.as_ref(), "an overshoot in % of the reference")?,
                    undershoot_percent: self.non_negative(&at("undershoot_percent"), raw.undershoot_percent.as_ref(), "an undershoot (the most the response goes the wrong way) in % of the reference")?,
                };
                if t.rise_time_s.is_none()
                    && t.settling_time_s.is_none()
                    && t.overshoot_percent.is_none()
                    && t.undershoot_percent.is_none()
                {
                    return Err(self.err(name.span(), f.to_string(), "a step requirement needs at least one target: rise_time_s, settling_time_s, overshoot_percent or undershoot_percent"));
                }
                RequirementKind::Step(t)
            }
            "coupling" => {
                let reference =
                    self.tracked_output(f, "reference", name, raw.reference.as_ref())?;
                let output = self.output(f, name, raw.output.as_ref())?;
                if output == reference {
                    let s = raw.output.as_ref().expect("validated").span();
                    return Err(self.err(s, at("output"), "a coupling's output must differ from its reference (the response of an output to its own reference is a `step` requirement)"));
                }
                let peak = self
                    .positive(&at("peak"), raw.peak.as_ref(), "the largest |output| / its scale during the step")?
                    .ok_or_else(|| self.err(name.span(), at("peak"), "a coupling requirement needs `peak`: the largest |output| / its scale during the step, a number > 0"))?;
                let back_within = match &raw.back_within {
                    None => None,
                    Some(b) => Some(self.back_within(&at("back_within"), b)?),
                };
                RequirementKind::Coupling(CouplingTargets {
                    reference,
                    output,
                    peak,
                    back_within,
                })
            }
            "disk_margin" => {
                let point = match &raw.at {
                    None => LoopPoint::Inputs,
                    Some(a) => match a.get_ref().as_str() {
                        "inputs" => LoopPoint::Inputs,
                        "outputs" => LoopPoint::Outputs,
                        other => return Err(self.err(a.span(), at("at"), format!("`at` must be \"inputs\" (each plant input loop broken in turn; the default) or \"outputs\" (each measured output), got \"{other}\""))),
                    },
                };
                let all_loops = match &raw.loops {
                    None => false,
                    Some(l) => match l.get_ref().as_str() {
                        "each" => false,
                        "all" => true,
                        other => return Err(self.err(l.span(), at("loops"), format!("`loops` must be \"each\" (one loop broken at a time; the default) or \"all\" (every loop at `at` at once), got \"{other}\""))),
                    },
                };
                let gm = self
                    .positive(
                        &at("gain_margin_db"),
                        raw.gain_margin_db.as_ref(),
                        "a gain margin in dB (6 dB ↔ ±36.9° of phase on the balanced disk)",
                    )?
                    .ok_or_else(|| {
                        self.err(
                            name.span(),
                            at("gain_margin_db"),
                            "a disk_margin requirement needs `gain_margin_db`, a number > 0 (dB)",
                        )
                    })?;
                RequirementKind::DiskMargin {
                    at: point,
                    all_loops,
                    gain_margin_db: gm,
                }
            }
            "poles" => {
                let band = match &raw.band_rad_s {
                    None => [0.0, f64::INFINITY],
                    Some(b) => self.band(&at("band_rad_s"), b)?,
                };
                let min_damping = match &raw.min_damping {
                    None => None,
                    Some(z) => {
                        let x = *z.get_ref();
                        if !(0.0..=1.0).contains(&x) {
                            return Err(self.err(
                                z.span(),
                                at("min_damping"),
                                format!("a damping ratio must lie in [0, 1], got {x}"),
                            ));
                        }
                        Some(x)
                    }
                };
                let min_decay = self.non_negative(
                    &at("min_decay_rad_s"),
                    raw.min_decay_rad_s.as_ref(),
                    "a decay rate −Re s in rad/s",
                )?;
                if min_damping.is_none() && min_decay.is_none() {
                    return Err(self.err(name.span(), f.to_string(), "a poles requirement needs `min_damping` (in [0, 1]) or `min_decay_rad_s` (≥ 0), or both"));
                }
                RequirementKind::Poles {
                    band_rad_s: band,
                    min_damping,
                    min_decay_rad_s: min_decay,
                }
            }
            _ => {
                let margin = self
                    .positive(
                        &at("margin"),
                        raw.margin.as_ref(),
                        "the scale of the box of stated ranges on which μ must certify stability",
                    )?
                    .unwrap_or(DEFAULT_ROBUST_STABILITY_MARGIN);
                RequirementKind::RobustStability { margin }
            }
        };
        let over = match &raw.over {
            None => Over::Box,
            Some(o) => match o.get_ref().as_str() {
                "nominal" => Over::Nominal,
                "box" => Over::Box,
                other => return Err(self.err(o.span(), at("over"), format!("`over` must be \"nominal\" (the nominal plant) or \"box\" (every exact plant in the box of stated ranges; the default), got \"{other}\""))),
            },
        };
        let default_hard = !matches!(
            kind_spec,
            RequirementKind::Step(_) | RequirementKind::Coupling(_)
        );
        let hard = raw.hard.as_ref().map_or(default_hard, |h| *h.get_ref());
        if let RequirementKind::RobustStability { .. } = kind_spec {
            if !hard || over == Over::Nominal {
                let s = raw.hard.as_ref().filter(|_| !hard).map_or_else(
                    || raw.over.as_ref().expect("over given").span(),
                    |h| h.span(),
                );
                return Err(self.err(s, f.to_string(), "robust stability is a hard requirement over the box (μ certifies the box scaled by `margin`): leave `hard` and `over` out"));
            }
        }
        Ok(RequirementSpec {
            name: name.get_ref().clone(),
            kind: kind_spec,
            over,
            hard,
            line: self.src.line_col(r.span().start).0,
        })
    }

    /// Rejects a field given that does not belong to kind `k`.
    fn only(&self, f: &str, k: &str, raw: &RawRequirement, own: &[&str]) -> R<()> {
        let given: [(&str, Option<std::ops::Range<usize>>); 15] = [
            ("output", raw.output.as_ref().map(|s| s.span())),
            ("reference", raw.reference.as_ref().map(|s| s.span())),
            ("rise_time_s", raw.rise_time_s.as_ref().map(|s| s.span())),
            (
                "settling_time_s",
                raw.settling_time_s.as_ref().map(|s| s.span()),
            ),
            (
                "overshoot_percent",
                raw.overshoot_percent.as_ref().map(|s| s.span()),
            ),
            (
                "undershoot_percent",
                raw.undershoot_percent.as_ref().map(|s| s.span()),
            ),
            ("peak", raw.peak.as_ref().map(|s| s.span())),
            ("back_within", raw.back_within.as_ref().map(|s| s.span())),
            ("at", raw.at.as_ref().map(|s| s.span())),
            ("loops", raw.loops.as_ref().map(|s| s.span())),
            (
                "gain_margin_db",
                raw.gain_margin_db.as_ref().map(|s| s.span()),
            ),
            ("band_rad_s", raw.band_rad_s.as_ref().map(|s| s.span())),
            ("min_damping", raw.min_damping.as_ref().map(|s| s.span())),
            (
                "min_decay_rad_s",
                raw.min_decay_rad_s.as_ref().map(|s| s.span()),
            ),
            ("margin", raw.margin.as_ref().map(|s| s.span())),
        ];
        for (field, span) in given {
            if let Some(span) = span {
                if !own.contains(&field) {
                    let mut valid: Vec<&str> = COMMON.to_vec();
                    valid.extend(own);
                    return Err(self.err(
                        span,
                        format!("{f}.{field}"),
                        format!("`{field}` does not belong to a requirement of kind \"{k}\"; its fields are: {}", valid.join(", ")),
                    ));
                }
            }
        }
        Ok(())
    }

    fn output(&self, f: &str, name: &Spanned<String>, raw: Option<&Spanned<String>>) -> R<usize> {
        let Some(o) = raw else {
            return Err(self.err(
                name.span(),
                format!("{f}.output"),
                format!(
                    "this requirement needs `output`: a plant output (one of {})",
                    list(self.outputs)
                ),
            ));
        };
        self.outputs
            .iter()
            .position(|s| &s.name == o.get_ref())
            .ok_or_else(|| {
                self.err(
                    o.span(),
                    format!("{f}.output"),
                    format!(
                        "unknown plant output `{}`; the outputs are: {}",
                        o.get_ref(),
                        list(self.outputs)
                    ),
                )
            })
    }

    /// A plant output that some structure tracks (a K2 element reads its error).
    fn tracked_output(
        &self,
        f: &str,
        field: &str,
        name: &Spanned<String>,
        raw: Option<&Spanned<String>>,
    ) -> R<usize> {
        let tracked: Vec<usize> = {
            let mut t: Vec<usize> = self
                .structures
                .iter()
                .flat_map(|s| s.tracked_outputs())
                .collect();
            t.sort_unstable();
            t.dedup();
            t
        };
        let names = tracked
            .iter()
            .map(|&i| self.outputs[i].name.as_str())
            .collect::<Vec<_>>()
            .join(", ");
        let what = if names.is_empty() {
            "no structure tracks an output (add a loop = \"K2\" element)".to_string()
        } else {
            format!("the tracked outputs are: {names}")
        };
        let Some(o) = raw else {
            return Err(self.err(
                name.span(),
                format!("{f}.{field}"),
                format!("this requirement needs `{field}`: a tracked output, whose reference is stepped; {what}"),
            ));
        };
        let Some(i) = self.outputs.iter().position(|s| &s.name == o.get_ref()) else {
            return Err(self.err(
                o.span(),
                format!("{f}.{field}"),
                format!(
                    "unknown plant output `{}`; the outputs are: {}",
                    o.get_ref(),
                    list(self.outputs)
                ),
            ));
        };
        if !tracked.contains(&i) {
            return Err(self.err(
                o.span(),
                format!("{f}.{field}"),
                format!(
                    "`{}` is not tracked by any structure, so it has no reference to step; {what}",
                    o.get_ref()
                ),
            ));
        }
        Ok(i)
    }

    fn number(
        &self,
        field: &str,
        v: Option<&Spanned<f64>>,
        ok: fn(f64) -> bool,
        rule: &str,
        what: &str,
    ) -> R<Option<f64>> {
        match v {
            None => Ok(None),
            Some(x) if x.get_ref().is_finite() && ok(*x.get_ref()) => Ok(Some(*x.get_ref())),
            Some(x) => Err(self.err(
                x.span(),
                field.to_string(),
                format!(
                    "expected {what}, a finite number {rule}, got {}",
                    x.get_ref()
                ),
            )),
        }
    }

    fn positive(&self, field: &str, v: Option<&Spanned<f64>>, what: &str) -> R<Option<f64>> {
        self.number(field, v, |x| x > 0.0, "> 0", what)
    }

    fn non_negative(&self, field: &str, v: Option<&Spanned<f64>>, what: &str) -> R<Option<f64>> {
        self.number(field, v, |x| x >= 0.0, "≥ 0", what)
    }

    /// `[band, time_s]`: band ≥ 0, time > 0.
    fn back_within(&self, field: &str, b: &Spanned<Vec<Spanned<f64>>>) -> R<(f64, f64)> {
        let v = b.get_ref();
        if v.len() != 2 {
            return Err(self.err(b.span(), field.to_string(), format!("`back_within` is [band, time_s]: |output| / its scale ≤ band (≥ 0) from time_s (> 0) on; got {} numbers", v.len())));
        }
        let band = self.non_negative(
            &format!("{field}[1]"),
            Some(&v[0]),
            "a band on |output| / its scale",
        )?;
        let time = self.positive(&format!("{field}[2]"), Some(&v[1]), "a time in s")?;
        Ok((band.expect("given"), time.expect("given")))
    }

    /// `[lo, hi]` rad/s: 0 ≤ lo < hi (hi may be `inf`).
    fn band(&self, field: &str, b: &Spanned<Vec<Spanned<f64>>>) -> R<[f64; 2]> {
        let v = b.get_ref();
        if v.len() != 2 {
            return Err(self.err(b.span(), field.to_string(), format!("`band_rad_s` is [lo, hi]: the poles with lo ≤ |s| ≤ hi (rad/s, 0 ≤ lo < hi, hi may be inf); got {} numbers", v.len())));
        }
        let (lo, hi) = (*v[0].get_ref(), *v[1].get_ref());
        if !(lo.is_finite() && lo >= 0.0) {
            return Err(self.err(
                v[0].span(),
                format!("{field}[1]"),
                format!("the band's lower end must be a finite number ≥ 0 rad/s, got {lo}"),
            ));
        }
        if hi.is_nan() || hi <= lo {
            return Err(self.err(v[1].span(), format!("{field}[2]"), format!("the band's upper end must exceed its lower end {lo} rad/s (lo < hi; inf for no upper end), got {hi}")));
        }
        Ok([lo, hi])
    }
}
