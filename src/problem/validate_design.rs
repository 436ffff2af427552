//! Validation of the `[design]` section: [`RawDesign`] → [`DesignSpec`]. Names are
//! resolved to signal indices, every parameter's initial value and bounds are checked
//! against its kind (gains are free, poles, zeros and damping are positive), state-space
//! matrices are shaped and their initial A is Hurwitz. Every failure is an
//! [`InputError`] at the span of the offending value, with a field path such as
//! `design.structures[1].elements[2].gain.lower` (1-based, as elsewhere in the file).

#![allow(non_snake_case)]

use super::design::{
    DesignSettings, DesignSpec, ElementKindSpec, ElementSpec, LoopKind, MatrixSpec, ParamSpec,
    PerformanceSpec, StructureSpec, WeightSpec, DEFAULT_START_DAMPING_RAD_S, MAX_DK_STARTS,
};
use super::fields::{check_identifier, list, matrix};
use super::location::{InputError, Source};
use super::schema::{
    RawBound, RawDesign, RawElement, RawFixed, RawMatrixParam, RawPerformance, RawScalarParam,
    RawStructure, RawVectorParam, RawWeight,
};
use super::Signal;
use crate::linalg::eigenvalues_real;
use std::ops::Range;
use toml::Spanned;

type R<T> = Result<T, InputError>;

/// The element kinds, as the file spells them.
const KINDS: &str =
    "\"gain\", \"pi\", \"lead_lag\", \"roll_off\", \"second_order\", \"state_space\"";
/// Largest number of random starts accepted.
const MAX_RANDOM_STARTS: i64 = 10_000;
/// Largest order of a state-space element accepted.
const MAX_ORDER: i64 = 1_000;

/// Validates the `[design]` section, if there is one. `inputs` and `outputs` are the
/// plant's (already validated) signals.
pub(super) fn design(
    src: &Source<'_>,
    raw: Option<&RawDesign>,
    inputs: &[Signal],
    outputs: &[Signal],
) -> R<Option<DesignSpec>> {
    let Some(d) = raw else {
        return Ok(None);
    };
    let v = Validator {
        src,
        inputs,
        outputs,
    };
    v.design(d).map(Some)
}

struct Validator<'s, 'a> {
    src: &'s Source<'a>,
    inputs: &'s [Signal],
    outputs: &'s [Signal],
}

/// One value of a parameter with where it is (or where its default applies).
#[derive(Clone)]
struct Val {
    x: f64,
    span: Range<usize>,
    field: String,
    given: bool,
}

/// What values a parameter may take.
#[derive(Clone, Copy)]
enum Rule {
    /// any real number (gains)
    Free,
    /// > 0; the text says what a non-positive value would do
    Positive(&'static str),
    /// ≥ 0; likewise
    NonNegative(&'static str),
}

/// The sign rules of the filter kinds' scalar parameters, with what breaking them would do.
const POLE: Rule = Rule::Positive("the element's pole would not be in the open left half-plane");
const ZERO: Rule = Rule::Positive(
    "the element's zero would not be in the open left half-plane (and tuning works on its logarithm)",
);
const ZETA_ZERO: Rule = Rule::NonNegative(
    "a negative damping of the numerator puts the element's zeros in the right half-plane",
);

impl Validator<'_, '_> {
    fn err(
        &self,
        span: Range<usize>,
        field: impl Into<String>,
        msg: impl Into<String>,
    ) -> InputError {
        self.src.error(span, field, msg)
    }

    fn line(&self, span: &Range<usize>) -> usize {
        self.src.line_col(span.start).0
    }

    fn design(&self, d: &RawDesign) -> R<DesignSpec> {
        let measured = match &d.measured {
            None => (0..self.outputs.len()).collect(),
            Some(m) => {
                let mut idx: Vec<usize> = self
                    .names("design.measured", m, self.outputs, "plant output")?
                    .into_iter()
                    .map(|(i, _)| i)
                    .collect();
                idx.sort_unstable();
                idx
            }
        };

        let mut settings = DesignSettings::default();
        if let Some(v) = &d.stabilization_margin_rad_s {
            let x = *v.get_ref();
            if !(x.is_finite() && x > 0.0) {
                return Err(self.err(
                    v.span(),
                    "design.stabilization_margin_rad_s",
                    format!("the stabilization margin must be a finite number > 0 rad/s (stabilization stops once the nominal closed-loop spectral abscissa is below −margin; default 0.01), got {x}"),
                ));
            }
            settings.stabilization_margin_rad_s = x;
        }
        if let Some(v) = &d.random_starts {
            let x = *v.get_ref();
            if !(0..=MAX_RANDOM_STARTS).contains(&x) {
                return Err(self.err(
                    v.span(),
                    "design.random_starts",
                    format!("the number of random starts must be an integer between 0 and {MAX_RANDOM_STARTS} (default 20), got {x}"),
                ));
            }
            settings.random_starts = x as usize;
        }
        if let Some(v) = &d.tune_to_requirements {
            settings.tune_to_requirements = *v.get_ref();
        }

        let raw_structures = match &d.structures {
            Some(s) if !s.get_ref().is_empty() => s,
            other => {
                let at = other
                    .as_ref()
                    .map(|s| s.span())
                    .unwrap_or_else(|| header_span(self.src.text));
                return Err(self.err(
                    at,
                    "design.structures",
                    "a [design] section needs at least one structure: add a [[design.structures]] table with a `name` and its [[design.structures.elements]] (see problems/mach8_flex.toml)",
                ));
            }
        };
        let mut structures: Vec<StructureSpec> = Vec::new();
        for (k, rs) in raw_structures.get_ref().iter().enumerate() {
            let s = self.structure(k, rs, &measured)?;
            if let Some(prev) = structures.iter().find(|p| p.name == s.name) {
                let name = rs.get_ref().name.as_ref().expect("validated");
                return Err(self.err(
                    name.span(),
                    format!("design.structures[{}].name", k + 1),
                    format!(
                        "structure `{}` is defined twice (first at line {}); structure names must be unique",
                        s.name, prev.line
                    ),
                ));
            }
            structures.push(s);
        }

        settings.default_structure = match &d.default_structure {
            None => structures[0].name.clone(),
            Some(n) => {
                let name = n.get_ref().trim();
                if !structures.iter().any(|s| s.name == name) {
                    return Err(self.err(
                        n.span(),
                        "design.default_structure",
                        format!(
                            "default_structure `{name}` names no structure; the file defines: {}",
                            structures
                                .iter()
                                .map(|s| s.name.as_str())
                                .collect::<Vec<_>>()
                                .join(", ")
                        ),
                    ));
                }
                name.to_string()
            }
        };

        let performance = match &d.performance {
            None => None,
            Some(p) => Some(self.performance(p, &measured)?),
        };

        let requirements = super::validate_requirements::requirements(
            self.src,
            d.requirements.as_ref(),
            self.outputs,
            &structures,
        )?;

        Ok(DesignSpec {
            settings,
            measured,
            structures,
            performance,
            requirements,
        })
    }

    fn structure(
        &self,
        k: usize,
        rs: &Spanned<RawStructure>,
        measured: &[usize],
    ) -> R<StructureSpec> {
        let f = format!("design.structures[{}]", k + 1);
        let r = rs.get_ref();
        let Some(name) = &r.name else {
            return Err(self.err(
                rs.span(),
                format!("{f}.name"),
                "a structure needs a `name` (for example name = \"classical\"), by which it is chosen",
            ));
        };
        check_identifier(self.src, name, &format!("{f}.name"), "structure name")?;
        let sname = name.get_ref().clone();
        let description = r
            .description
            .as_ref()
            .map(|d| d.get_ref().trim().to_string())
            .unwrap_or_default();
        let start_damping_rad_s = match &r.start_damping_rad_s {
            None => vec![DEFAULT_START_DAMPING_RAD_S],
            Some(list) => self.start_dampings(&f, list)?,
        };
        let raw_elements = match &r.elements {
            Some(e) if !e.get_ref().is_empty() => e,
            other => {
                let at = other.as_ref().map_or_else(|| name.span(), |e| e.span());
                return Err(self.err(
                    at,
                    format!("{f}.elements"),
                    format!("structure `{sname}` has no elements; add at least one [[design.structures.elements]] table after its [[design.structures]] header"),
                ));
            }
        };
        let mut elements: Vec<ElementSpec> = Vec::new();
        for (j, re) in raw_elements.get_ref().iter().enumerate() {
            let fe = format!("{f}.elements[{}]", j + 1);
            let e = self.element(&fe, re, measured)?;
            if let Some(prev) = elements.iter().find(|p| p.name == e.name) {
                let at = re.get_ref().name.as_ref().expect("validated").span();
                return Err(self.err(
                    at,
                    format!("{fe}.name"),
                    format!(
                        "element `{}` is defined twice in structure `{sname}` (first at line {}); element names must be unique within a structure",
                        e.name, prev.line
                    ),
                ));
            }
            elements.push(e);
        }
        let s = StructureSpec {
            name: sname,
            description,
            start_damping_rad_s,
            elements,
            line: self.line(&name.span()),
        };
        if s.n_tunable() == 0 {
            return Err(self.err(
                name.span(),
                format!("{f}.name"),
                format!(
                    "structure `{}` has no tunable parameter: its {} parameter(s) are all fixed (or held at 0 by a pattern); set `fixed = false` on at least one",
                    s.name,
                    s.n_parameters()
                ),
            ));
        }
        Ok(s)
    }

    /// `start_damping_rad_s`: 1 to [`MAX_DK_STARTS`] finite values > 0 rad/s.
    fn start_dampings(&self, f: &str, list: &Spanned<Vec<Spanned<f64>>>) -> R<Vec<f64>> {
        let field = format!("{f}.start_damping_rad_s");
        let n = list.get_ref().len();
        if !(1..=MAX_DK_STARTS).contains(&n) {
            return Err(self.err(
                list.span(),
                field,
                format!("list 1 to {MAX_DK_STARTS} start dampings in rad/s (the D–K iteration runs once from each; default [{DEFAULT_START_DAMPING_RAD_S}]), got {n}"),
            ));
        }
        list.get_ref()
            .iter()
            .enumerate()
            .map(|(i, v)| {
                let x = *v.get_ref();
                if x.is_finite() && x > 0.0 {
                    Ok(x)
                } else {
                    Err(self.err(
                        v.span(),
                        format!("{field}[{}]", i + 1),
                        format!("a start damping must be a finite number > 0 rad/s (the D–K iteration starts from a nominal loop with spectral abscissa below −this), got {x}"),
                    ))
                }
            })
            .collect()
    }

    fn element(&self, f: &str, re: &Spanned<RawElement>, measured: &[usize]) -> R<ElementSpec> {
        let e = re.get_ref();
        let Some(name) = &e.name else {
            return Err(self.err(
                re.span(),
                format!("{f}.name"),
                "an element needs a `name` (for example name = \"pitch\"), used in messages and results",
            ));
        };
        check_identifier(self.src, name, &format!("{f}.name"), "element name")?;

        let Some(lp) = &e.loop_kind else {
            return Err(self.err(
                name.span(),
                format!("{f}.loop"),
                "an element needs `loop = \"K1\"` (feedback of measured outputs, u = −K1 y) or `loop = \"K2\"` (tracking, u = K2 e with e = r − y)",
            ));
        };
        let loop_kind = match lp.get_ref().as_str() {
            "K1" => LoopKind::Feedback,
            "K2" => LoopKind::Tracking,
            other => {
                return Err(self.err(
                    lp.span(),
                    format!("{f}.loop"),
                    format!("loop must be \"K1\" (feedback of measured outputs, u = −K1 y) or \"K2\" (tracking, u = K2 e with e = r − y), got \"{other}\""),
                ))
            }
        };

        let Some(kind) = &e.kind else {
            return Err(self.err(
                name.span(),
                format!("{f}.kind"),
                format!("an element needs a `kind`: one of {KINDS}"),
            ));
        };
        let k = kind.get_ref().as_str();
        let allowed: &[&str] = match k {
            "gain" => &["gain"],
            "pi" => &["kp", "ki"],
            "lead_lag" => &["gain", "zero_rad_s", "pole_rad_s"],
            "roll_off" => &["gain", "pole_rad_s"],
            "second_order" => &["gain", "omega_n_rad_s", "zeta_zero", "zeta_pole"],
            "state_space" => &["order", "A", "B", "C", "D"],
            other => {
                return Err(self.err(
                    kind.span(),
                    format!("{f}.kind"),
                    format!("unknown kind \"{other}\"; valid kinds are: {KINDS}"),
                ))
            }
        };

        // inputs: plant outputs read (tracked outputs for K2), all measured
        let Some(raw_inputs) = &e.inputs else {
            return Err(self.err(
                name.span(),
                format!("{f}.inputs"),
                "an element needs `inputs = [..]`: the plant outputs it reads (for K2: the tracked outputs whose error e = r − y it reads)",
            ));
        };
        let read = self.names(
            &format!("{f}.inputs"),
            raw_inputs,
            self.outputs,
            "plant output",
        )?;
        for (k, (i, at)) in read.iter().enumerate() {
            if measured.contains(i) {
                continue;
            }
            let sig = &self.outputs[*i].name;
            let meas = measured
                .iter()
                .map(|&m| self.outputs[m].name.as_str())
                .collect::<Vec<_>>()
                .join(", ");
            let msg = match loop_kind {
                LoopKind::Feedback => format!("`{sig}` is not measured (design.measured = [{meas}]): an element can only read measured outputs; add it to `measured` or read another output"),
                LoopKind::Tracking => format!("`{sig}` is a tracked output that is not measured (design.measured = [{meas}]): its tracking error e = r − y needs the measurement of y; add it to `measured`"),
            };
            return Err(self.err(at.clone(), format!("{f}.inputs[{}]", k + 1), msg));
        }
        let inputs: Vec<usize> = read.iter().map(|(i, _)| *i).collect();
        let input_names: Vec<String> = inputs
            .iter()
            .map(|&i| self.outputs[i].name.clone())
            .collect();

        // output(s): plant inputs driven
        let outputs = if k == "state_space" {
            if let Some(o) = &e.output {
                return Err(self.err(
                    o.span(),
                    format!("{f}.output"),
                    "a state_space element drives a list of plant inputs: write `outputs = [\"...\"]`, not `output`",
                ));
            }
            let Some(os) = &e.outputs else {
                return Err(self.err(
                    kind.span(),
                    format!("{f}.outputs"),
                    format!("a state_space element needs `outputs = [..]`: the plant inputs it drives (of {})", list(self.inputs)),
                ));
            };
            self.names(&format!("{f}.outputs"), os, self.inputs, "plant input")?
                .into_iter()
                .map(|(i, _)| i)
                .collect()
        } else {
            if let Some(os) = &e.outputs {
                return Err(self.err(
                    os.span(),
                    format!("{f}.outputs"),
                    format!("only a state_space element drives several plant inputs; a {k} element drives one: write `output = \"...\"`"),
                ));
            }
            let Some(o) = &e.output else {
                return Err(self.err(
                    kind.span(),
                    format!("{f}.output"),
                    format!("a {k} element needs `output = \"...\"`: the plant input it drives (one of {})", list(self.inputs)),
                ));
            };
            match self.inputs.iter().position(|s| &s.name == o.get_ref()) {
                Some(i) => vec![i],
                None => {
                    return Err(self.err(
                        o.span(),
                        format!("{f}.output"),
                        format!(
                            "unknown plant input `{}`; valid plant inputs are: {}",
                            o.get_ref(),
                            list(self.inputs)
                        ),
                    ))
                }
            }
        };

        // fields that do not belong to the kind
        let present: [(&str, Option<Range<usize>>); 13] = [
            ("gain", e.gain.as_ref().map(|x| x.span())),
            ("kp", e.kp.as_ref().map(|x| x.span())),
            ("ki", e.ki.as_ref().map(|x| x.span())),
            ("zero_rad_s", e.zero_rad_s.as_ref().map(|x| x.span())),
            ("pole_rad_s", e.pole_rad_s.as_ref().map(|x| x.span())),
            ("omega_n_rad_s", e.omega_n_rad_s.as_ref().map(|x| x.span())),
            ("zeta_zero", e.zeta_zero.as_ref().map(|x| x.span())),
            ("zeta_pole", e.zeta_pole.as_ref().map(|x| x.span())),
            ("order", e.order.as_ref().map(|x| x.span())),
            ("A", e.A.as_ref().map(|x| x.span())),
            ("B", e.B.as_ref().map(|x| x.span())),
            ("C", e.C.as_ref().map(|x| x.span())),
            ("D", e.D.as_ref().map(|x| x.span())),
        ];
        for (field, at) in &present {
            if let Some(at) = at {
                if !allowed.contains(field) {
                    return Err(self.err(
                        at.clone(),
                        format!("{f}.{field}"),
                        format!(
                            "`{field}` does not belong to a {k} element, whose parameters are: {}; remove it or change `kind`",
                            allowed.join(", ")
                        ),
                    ));
                }
            }
        }
        let need = |field: &str, what: &str| {
            self.err(
                kind.span(),
                format!("{f}.{field}"),
                format!("a {k} element needs `{field}` ({what})"),
            )
        };
        let gain_what = "one gain per input, in the order of `inputs`";
        let vector = |field: &str, raw: &Option<Spanned<RawVectorParam>>, what: &str| match raw {
            Some(r) => self.vector(&format!("{f}.{field}"), field, r, &input_names),
            None => Err(need(field, what)),
        };
        let scalar = |field: &str,
                      raw: &Option<Spanned<RawScalarParam>>,
                      rule: Rule,
                      what: &str| {
            match raw {
                Some(r) => self.scalar(&format!("{f}.{field}"), field, r, rule),
                None => Err(need(field, what)),
            }
        };
        let pos = "an initial value > 0";
        let kind_spec = match k {
            "gain" => ElementKindSpec::Gain {
                gain: vector("gain", &e.gain, gain_what)?,
            },
            "pi" => ElementKindSpec::Pi {
                kp: vector("kp", &e.kp, "the proportional gains, one per input")?,
                ki: vector("ki", &e.ki, "the integral gains, one per input")?,
            },
            "lead_lag" => ElementKindSpec::LeadLag {
                gain: vector("gain", &e.gain, gain_what)?,
                zero_rad_s: scalar("zero_rad_s", &e.zero_rad_s, ZERO, pos)?,
                pole_rad_s: scalar("pole_rad_s", &e.pole_rad_s, POLE, pos)?,
            },
            "roll_off" => ElementKindSpec::RollOff {
                gain: vector("gain", &e.gain, gain_what)?,
                pole_rad_s: scalar("pole_rad_s", &e.pole_rad_s, POLE, pos)?,
            },
            "second_order" => ElementKindSpec::SecondOrder {
                gain: vector("gain", &e.gain, gain_what)?,
                omega_n_rad_s: scalar("omega_n_rad_s", &e.omega_n_rad_s, POLE, pos)?,
                zeta_zero: scalar("zeta_zero", &e.zeta_zero, ZETA_ZERO, "an initial value ≥ 0")?,
                zeta_pole: scalar("zeta_pole", &e.zeta_pole, POLE, pos)?,
            },
            _ => self.state_space(f, e, &kind.span(), inputs.len(), outputs.len())?,
        };
        Ok(ElementSpec {
            name: name.get_ref().clone(),
            loop_kind,
            inputs,
            outputs,
            kind: kind_spec,
            line: self.line(&name.span()),
        })
    }

    /// Signal names resolved to indices (with each name's span): at least one, each known,
    /// none twice.
    fn names(
        &self,
        field: &str,
        names: &Spanned<Vec<Spanned<String>>>,
        signals: &[Signal],
        kind: &str,
    ) -> R<Vec<(usize, Range<usize>)>> {
        if names.get_ref().is_empty() {
            return Err(self.err(
                names.span(),
                field,
                format!("list at least one {kind} (of {})", list(signals)),
            ));
        }
        let mut out: Vec<(usize, Range<usize>)> = Vec::new();
        for (k, s) in names.get_ref().iter().enumerate() {
            let name = s.get_ref();
            let fk = format!("{field}[{}]", k + 1);
            match signals.iter().position(|x| &x.name == name) {
                Some(i) if out.iter().any(|(j, _)| *j == i) => {
                    return Err(self.err(
                        s.span(),
                        fk,
                        format!("{kind} `{name}` is listed twice; list each once"),
                    ))
                }
                Some(i) => out.push((i, s.span())),
                None => {
                    return Err(self.err(
                        s.span(),
                        fk,
                        format!(
                            "unknown {kind} `{name}`; valid {kind}s are: {}",
                            list(signals)
                        ),
                    ))
                }
            }
        }
        Ok(out)
    }

    /// A vector parameter with one entry per input signal (gains: free, default
    /// initial 0, no bounds).
    fn vector(
        &self,
        field: &str,
        what: &str,
        raw: &Spanned<RawVectorParam>,
        names: &[String],
    ) -> R<Vec<ParamSpec>> {
        let n = names.len();
        let whole = raw.span();
        let count = |at: Range<usize>, fld: &str, got: usize| {
            self.err(
                at,
                fld,
                format!(
                    "{got} entries given, but the element has {n} input{} ({}): give one per input, in the order of `inputs`",
                    if n == 1 { "" } else { "s" },
                    names.join(", ")
                ),
            )
        };
        let default = |x: f64, key: &str| Val {
            x,
            span: whole.clone(),
            field: format!("{field}.{key}"),
            given: false,
        };
        let entries = |v: &[Spanned<f64>], fld: &str| -> Vec<Val> {
            v.iter()
                .enumerate()
                .map(|(j, x)| Val {
                    x: *x.get_ref(),
                    span: x.span(),
                    field: format!("{fld}[{}]", j + 1),
                    given: true,
                })
                .collect()
        };
        let (init, lower, upper, fixed) = match raw.get_ref() {
            RawVectorParam::Bare(v) => {
                if v.len() != n {
                    return Err(count(whole, field, v.len()));
                }
                (
                    entries(v, field),
                    vec![default(f64::NEG_INFINITY, "lower"); n],
                    vec![default(f64::INFINITY, "upper"); n],
                    vec![false; n],
                )
            }
            RawVectorParam::Table(t) => {
                let init = match &t.initial {
                    None => vec![default(0.0, "initial"); n],
                    Some(a) => {
                        let fld = format!("{field}.initial");
                        if a.get_ref().len() != n {
                            return Err(count(a.span(), &fld, a.get_ref().len()));
                        }
                        entries(a.get_ref(), &fld)
                    }
                };
                let bound = |b: &Option<Spanned<RawBound>>, key: &str, dflt: f64| -> R<Vec<Val>> {
                    let fld = format!("{field}.{key}");
                    match b {
                        None => Ok(vec![default(dflt, key); n]),
                        Some(s) => match s.get_ref() {
                            RawBound::Scalar(x) => Ok(vec![
                                Val {
                                    x: *x,
                                    span: s.span(),
                                    field: fld,
                                    given: true,
                                };
                                n
                            ]),
                            RawBound::Array(v) if v.len() != n => {
                                Err(count(s.span(), &fld, v.len()))
                            }
                            RawBound::Array(v) => Ok(entries(v, &fld)),
                        },
                    }
                };
                let lower = bound(&t.lower, "lower", f64::NEG_INFINITY)?;
                let upper = bound(&t.upper, "upper", f64::INFINITY)?;
                let fixed = match &t.fixed {
                    None => vec![false; n],
                    Some(s) => match s.get_ref() {
                        RawFixed::Scalar(b) => vec![*b; n],
                        RawFixed::Array(v) if v.len() != n => {
                            return Err(count(s.span(), &format!("{field}.fixed"), v.len()))
                        }
                        RawFixed::Array(v) => v.iter().map(|b| *b.get_ref()).collect(),
                    },
                };
                (init, lower, upper, fixed)
            }
        };
        (0..n)
            .map(|j| {
                let label = format!("{what} for input `{}`", names[j]);
                self.param(&label, &init[j], &lower[j], &upper[j], fixed[j], Rule::Free)
            })
            .collect()
    }

    /// A scalar parameter of a filter kind: initial required, lower bound ≥ 0 (default 0),
    /// upper bound default +∞.
    fn scalar(
        &self,
        field: &str,
        what: &str,
        raw: &Spanned<RawScalarParam>,
        rule: Rule,
    ) -> R<ParamSpec> {
        let whole = raw.span();
        let val = |x: f64, span: Range<usize>, fld: String, given: bool| Val {
            x,
            span,
            field: fld,
            given,
        };
        let lower0 = val(0.0, whole.clone(), format!("{field}.lower"), false);
        let upper0 = val(
            f64::INFINITY,
            whole.clone(),
            format!("{field}.upper"),
            false,
        );
        match raw.get_ref() {
            RawScalarParam::Bare(x) => {
                let init = val(*x, whole.clone(), field.to_string(), true);
                self.param(what, &init, &lower0, &upper0, false, rule)
            }
            RawScalarParam::Table(t) => {
                let Some(i) = &t.initial else {
                    return Err(self.err(
                        whole,
                        format!("{field}.initial"),
                        format!(
                            "`{what}` needs an initial value: `initial = x` ({})",
                            match rule {
                                Rule::NonNegative(_) => "≥ 0",
                                _ => "> 0",
                            }
                        ),
                    ));
                };
                let init = val(*i.get_ref(), i.span(), format!("{field}.initial"), true);
                let opt = |s: &Option<Spanned<f64>>, d: &Val| match s {
                    Some(s) => val(*s.get_ref(), s.span(), d.field.clone(), true),
                    None => d.clone(),
                };
                let lower = opt(&t.lower, &lower0);
                let upper = opt(&t.upper, &upper0);
                let fixed = t.fixed.as_ref().is_some_and(|b| *b.get_ref());
                self.param(what, &init, &lower, &upper, fixed, rule)
            }
        }
    }

    /// The checks every parameter goes through, in this order: no NaN, a finite initial
    /// value, a lower bound ≥ 0 for a positive quantity, lower < upper, the kind's sign
    /// rule on the initial value, and the initial value within the bounds.
    fn param(
        &self,
        what: &str,
        init: &Val,
        lo: &Val,
        hi: &Val,
        fixed: bool,
        rule: Rule,
    ) -> R<ParamSpec> {
        for v in [init, lo, hi] {
            if v.x.is_nan() {
                return Err(self.err(
                    v.span.clone(),
                    v.field.clone(),
                    format!("{what}: NaN is not a valid value; give a number"),
                ));
            }
        }
        if !init.x.is_finite() {
            return Err(self.err(
                init.span.clone(),
                init.field.clone(),
                format!(
                    "{what}: the initial value must be a finite number, got {}",
                    init.x
                ),
            ));
        }
        if let Rule::Positive(_) | Rule::NonNegative(_) = rule {
            if lo.given && lo.x < 0.0 {
                return Err(self.err(
                    lo.span.clone(),
                    lo.field.clone(),
                    format!("{what}: the lower bound must be ≥ 0 (this quantity cannot be negative; 0, the default, means no bound), got {}", lo.x),
                ));
            }
        }
        if lo.x >= hi.x {
            let at = if lo.given { lo } else { hi };
            return Err(self.err(
                at.span.clone(),
                at.field.clone(),
                format!(
                    "{what}: the lower bound {} is not below the upper bound {}; bounds need lower < upper",
                    lo.x, hi.x
                ),
            ));
        }
        match rule {
            Rule::Positive(why) if init.x <= 0.0 => {
                return Err(self.err(
                    init.span.clone(),
                    init.field.clone(),
                    format!("{what} must be > 0, got {}: {why}", init.x),
                ))
            }
            Rule::NonNegative(why) if init.x < 0.0 => {
                return Err(self.err(
                    init.span.clone(),
                    init.field.clone(),
                    format!("{what} must be ≥ 0, got {}: {why}", init.x),
                ))
            }
            _ => {}
        }
        if init.x < lo.x || init.x > hi.x {
            let hint = if init.given {
                ""
            } else {
                " (no `initial` given, so it starts at 0); give `initial` within the bounds"
            };
            return Err(self.err(
                init.span.clone(),
                init.field.clone(),
                format!(
                    "{what}: the initial value {} is outside the bounds [{}, {}]{hint}",
                    init.x, lo.x, hi.x
                ),
            ));
        }
        Ok(ParamSpec {
            initial: init.x,
            lower: lo.x,
            upper: hi.x,
            fixed,
        })
    }

    fn state_space(
        &self,
        f: &str,
        e: &RawElement,
        kind_span: &Range<usize>,
        n_in: usize,
        n_out: usize,
    ) -> R<ElementKindSpec> {
        let Some(order) = &e.order else {
            return Err(self.err(
                kind_span.clone(),
                format!("{f}.order"),
                "a state_space element needs `order = n`: its number of states (an integer ≥ 1)",
            ));
        };
        let n = *order.get_ref();
        if !(1..=MAX_ORDER).contains(&n) {
            return Err(self.err(
                order.span(),
                format!("{f}.order"),
                format!("the order of a state_space element is its number of states, an integer between 1 and {MAX_ORDER}, got {n} (an element without states is a `gain`)"),
            ));
        }
        let n = n as usize;
        let need = |m: &str, shape: &str| {
            self.err(
                kind_span.clone(),
                format!("{f}.{m}"),
                format!("a state_space element needs `{m} = {{ initial = [[..]] }}` ({shape})"),
            )
        };
        let A = match &e.A {
            Some(a) => self.ss_matrix(&format!("{f}.A"), a, n, n, "order × order", false)?,
            None => return Err(need("A", &format!("order × order = {n}×{n}"))),
        };
        let B = match &e.B {
            Some(b) => self.ss_matrix(&format!("{f}.B"), b, n, n_in, "order × inputs", true)?,
            None => return Err(need("B", &format!("order × inputs = {n}×{n_in}"))),
        };
        let C = match &e.C {
            Some(c) => self.ss_matrix(&format!("{f}.C"), c, n_out, n, "outputs × order", true)?,
            None => return Err(need("C", &format!("outputs × order = {n_out}×{n}"))),
        };
        let D = match &e.D {
            Some(d) => {
                self.ss_matrix(&format!("{f}.D"), d, n_out, n_in, "outputs × inputs", true)?
            }
            None => MatrixSpec {
                initial: faer::Mat::zeros(n_out, n_in),
                pattern: vec![vec![true; n_in]; n_out],
                fixed: false,
            },
        };
        // the initial A must be Hurwitz
        let a_init = e.A.as_ref().and_then(|a| a.get_ref().initial.as_ref());
        let at = a_init.map_or_else(|| kind_span.clone(), |m| m.span());
        let field = format!("{f}.A.initial");
        let eig = eigenvalues_real(A.initial.as_ref()).map_err(|err| {
            self.err(
                at.clone(),
                field.clone(),
                format!("cannot compute the eigenvalues of the initial A: {err}"),
            )
        })?;
        if let Some(l) = eig
            .iter()
            .find(|l| l.re.is_nan() || l.re >= -super::design::STATE_SPACE_EPSILON)
        {
            return Err(self.err(
                at,
                field,
                format!(
                    "the initial A has the eigenvalue {:.6} {} {:.6}j with real part ≥ −{eps:e} rad/s: an element whose initial pole is unstable (or too close to the axis); tuning keeps the element's poles at Re λ ≤ −{eps:e} rad/s and must start there, so give a Hurwitz A",
                    l.re,
                    if l.im < 0.0 { '−' } else { '+' },
                    l.im.abs(),
                    eps = super::design::STATE_SPACE_EPSILON
                ),
            ));
        }
        Ok(ElementKindSpec::StateSpace {
            order: n,
            A,
            B,
            C,
            D,
        })
    }

    fn ss_matrix(
        &self,
        field: &str,
        raw: &Spanned<RawMatrixParam>,
        rows: usize,
        cols: usize,
        shape: &str,
        pattern_allowed: bool,
    ) -> R<MatrixSpec> {
        let r = raw.get_ref();
        let Some(init) = &r.initial else {
            return Err(self.err(
                raw.span(),
                format!("{field}.initial"),
                format!("the matrix needs `initial = [[..]]` ({shape} = {rows}×{cols})"),
            ));
        };
        let initial = matrix(
            self.src,
            &format!("{field}.initial"),
            init,
            rows,
            cols,
            shape,
        )?;
        let mut pattern = vec![vec![true; cols]; rows];
        if let Some(p) = &r.pattern {
            let pf = format!("{field}.pattern");
            if !pattern_allowed {
                return Err(self.err(
                    p.span(),
                    pf,
                    "`pattern` is not allowed on A: tuning writes A = S − L Lᵀ − εI (so that its poles stay in the open left half-plane), which has no fixed zeros; use `fixed = true` to hold A",
                ));
            }
            if p.get_ref().len() != rows {
                return Err(self.err(
                    p.span(),
                    pf,
                    format!(
                        "expected {rows} rows (the pattern has the shape of the matrix, {shape} = {rows}×{cols}), found {}",
                        p.get_ref().len()
                    ),
                ));
            }
            for (i, row) in p.get_ref().iter().enumerate() {
                if row.get_ref().len() != cols {
                    return Err(self.err(
                        row.span(),
                        format!("{pf}[{}]", i + 1),
                        format!(
                            "row {} has {} entries; expected {cols} ({shape} = {rows}×{cols})",
                            i + 1,
                            row.get_ref().len()
                        ),
                    ));
                }
                for (j, x) in row.get_ref().iter().enumerate() {
                    let b = match *x.get_ref() {
                        0 => false,
                        1 => true,
                        other => {
                            return Err(self.err(
                                x.span(),
                                format!("{pf}[{}][{}]", i + 1, j + 1),
                                format!(
                                "pattern entries are 1 (tunable) or 0 (held at zero), got {other}"
                            ),
                            ))
                        }
                    };
                    pattern[i][j] = b;
                    if !b && initial[(i, j)] != 0.0 {
                        let entry = &init.get_ref()[i].get_ref()[j];
                        return Err(self.err(
                            entry.span(),
                            format!("{field}.initial[{}][{}]", i + 1, j + 1),
                            format!(
                                "the entry is {} but pattern[{}][{}] = 0 holds it at zero; make it 0.0 or set the pattern entry to 1",
                                initial[(i, j)],
                                i + 1,
                                j + 1
                            ),
                        ));
                    }
                }
            }
        }
        Ok(MatrixSpec {
            initial,
            pattern,
            fixed: r.fixed.as_ref().is_some_and(|b| *b.get_ref()),
        })
    }

    fn performance(&self, p: &RawPerformance, measured: &[usize]) -> R<PerformanceSpec> {
        Ok(PerformanceSpec {
            tracking_error: self.weights(
                "tracking_error",
                p.tracking_error.as_deref(),
                true,
                measured,
            )?,
            control: self.weights("control", p.control.as_deref(), false, measured)?,
        })
    }

    fn weights(
        &self,
        which: &str,
        raw: Option<&[Spanned<RawWeight>]>,
        tracking: bool,
        measured: &[usize],
    ) -> R<Vec<WeightSpec>> {
        let mut out: Vec<WeightSpec> = Vec::new();
        let mut lines: Vec<usize> = Vec::new();
        for (k, rw) in raw.unwrap_or_default().iter().enumerate() {
            let f = format!("design.performance.{which}[{}]", k + 1);
            let w = rw.get_ref();
            let (key, wrong, signals, kind) = if tracking {
                ("output", &w.input, self.outputs, "plant output")
            } else {
                ("input", &w.output, self.inputs, "plant input")
            };
            if let Some(x) = wrong {
                let msg = if tracking {
                    "a tracking-error weight names the plant `output` whose error e = r − y it weighs, not an `input` (control weights go in `control`)"
                } else {
                    "a control weight names the plant `input` it weighs, not an `output` (tracking-error weights go in `tracking_error`)"
                };
                let other = if tracking { "input" } else { "output" };
                return Err(self.err(x.span(), format!("{f}.{other}"), msg));
            }
            let name = if tracking { &w.output } else { &w.input };
            let Some(name) = name else {
                return Err(self.err(
                    rw.span(),
                    format!("{f}.{key}"),
                    format!(
                        "the weight needs `{key} = \"...\"`: the {kind} it weighs (of {})",
                        list(signals)
                    ),
                ));
            };
            let Some(signal) = signals.iter().position(|s| &s.name == name.get_ref()) else {
                return Err(self.err(
                    name.span(),
                    format!("{f}.{key}"),
                    format!(
                        "unknown {kind} `{}`; valid {kind}s are: {}",
                        name.get_ref(),
                        list(signals)
                    ),
                ));
            };
            if tracking && !measured.contains(&signal) {
                return Err(self.err(
                    name.span(),
                    format!("{f}.{key}"),
                    format!("`{}` is not measured, so its tracking error e = r − y cannot be fed back; weigh a measured output or add it to `measured`", name.get_ref()),
                ));
            }
            if let Some(prev) = out.iter().position(|x| x.signal == signal) {
                return Err(self.err(
                    name.span(),
                    format!("{f}.{key}"),
                    format!(
                        "{kind} `{}` is weighted twice in `{which}` (first at line {}); give one weight per signal",
                        name.get_ref(),
                        lines[prev]
                    ),
                ));
            }
            let number = |v: &Option<Spanned<f64>>, key: &str, what: &str| -> R<f64> {
                let Some(v) = v else {
                    return Err(self.err(
                        rw.span(),
                        format!("{f}.{key}"),
                        format!("the weight needs `{key}` ({what}, a finite number > 0)"),
                    ));
                };
                let x = *v.get_ref();
                if !(x.is_finite() && x > 0.0) {
                    return Err(self.err(
                        v.span(),
                        format!("{f}.{key}"),
                        format!("`{key}` ({what}) must be a finite number > 0, got {x}"),
                    ));
                }
                Ok(x)
            };
            let m = number(
                &w.m,
                "m",
                "the high-frequency bound M of W(s) = (s/M + ω_B)/(s + ω_B A)",
            )?;
            let a = number(&w.a, "a", "the low-frequency bound A")?;
            let omega_b_rad_s = number(
                &w.omega_b_rad_s,
                "omega_b_rad_s",
                "the crossover frequency ω_B in rad/s",
            )?;
            out.push(WeightSpec {
                signal,
                m,
                a,
                omega_b_rad_s,
            });
            lines.push(self.line(&name.span()));
        }
        Ok(out)
    }
}

/// Where the `[design]` section starts (its first header), for errors about the section
/// as a whole; 0..0 if there is no header (an inline `design = { .. }`).
fn header_span(text: &str) -> Range<usize> {
    let mut pos = 0;
    for line in text.split_inclusive('\n') {
        let t = line.trim_start();
        if t.starts_with("[design]") || t.starts_with("[design.") || t.starts_with("[[design.") {
            let at = pos + (line.len() - t.len());
            return at..at + t.trim_end().len();
        }
        pos += line.len();
    }
    0..0
}

/// The field at a byte offset when it lies in a `[design]` table, with the 1-based
/// indices of the structure and element the table headers above it count to, e.g.
/// `design.structures[2].elements[1].gain`; `None` outside `[design]`.
pub(super) fn field_at(text: &str, offset: usize) -> Option<String> {
    let offset = offset.min(text.len());
    let (mut s, mut e, mut t, mut c, mut r) = (0usize, 0usize, 0usize, 0usize, 0usize);
    let mut header: Option<String> = None;
    let mut key = String::new();
    let mut pos = 0;
    for line in text.split_inclusive('\n') {
        if pos > offset {
            break;
        }
        pos += line.len();
        let l = line.trim();
        if l.starts_with('[') {
            key.clear();
            let array = l.starts_with("[[");
            let name = l.trim_start_matches('[');
            let name = name.split(']').next().unwrap_or("").trim();
            let name: String = name.chars().filter(|c| !c.is_whitespace()).collect();
            header = match (name.as_str(), array) {
                ("design.structures", true) => {
                    s += 1;
                    e = 0;
                    Some(format!("design.structures[{s}]"))
                }
                ("design.structures.elements", true) => {
                    e += 1;
                    Some(format!("design.structures[{s}].elements[{e}]"))
                }
                ("design.performance.tracking_error", true) => {
                    t += 1;
                    Some(format!("design.performance.tracking_error[{t}]"))
                }
                ("design.requirements", true) => {
                    r += 1;
                    Some(format!("design.requirements[{r}]"))
                }
                ("design.performance.control", true) => {
                    c += 1;
                    Some(format!("design.performance.control[{c}]"))
                }
                (n, false) if n.starts_with("design.structures.elements.") => Some(format!(
                    "design.structures[{s}].elements[{e}].{}",
                    &n["design.structures.elements.".len()..]
                )),
                (n, _) if n == "design" || n.starts_with("design.") => Some(n.to_string()),
                _ => None,
            };
        } else if let Some((k, _)) = l.split_once('=') {
            let k = k.trim();
            if !k.is_empty()
                && k.chars()
                    .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-' || c == '.')
            {
                key = k.to_string();
            }
        }
    }
    header.map(|h| {
        if key.is_empty() {
            h
        } else {
            format!("{h}.{key}")
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn field_at_counts_structures_and_elements() {
        let text = "[problem]\nname = \"x\"\n[design]\nrandom_starts = 2\n[[design.structures]]\nname = \"a\"\n[[design.structures.elements]]\nname = \"p\"\n[[design.structures]]\nname = \"b\"\n[[design.structures.elements]]\nname = \"q\"\n[[design.structures.elements]]\nkind = \"gain\"\n[design.structures.elements.gain]\nlowr = 1\n";
        let at = |needle: &str| field_at(text, text.find(needle).unwrap());
        assert_eq!(at("name = \"x\""), None);
        assert_eq!(at("random_starts").as_deref(), Some("design.random_starts"));
        assert_eq!(
            at("name = \"p\"").as_deref(),
            Some("design.structures[1].elements[1].name")
        );
        assert_eq!(
            at("name = \"b\"").as_deref(),
            Some("design.structures[2].name")
        );
        assert_eq!(
            at("kind = \"gain\"").as_deref(),
            Some("design.structures[2].elements[2].kind")
        );
        assert_eq!(
            at("lowr").as_deref(),
            Some("design.structures[2].elements[2].gain.lowr")
        );
    }

    #[test]
    fn header_span_finds_the_first_design_header() {
        let text = "a = 1\n\n  [[design.structures]]\nname = \"x\"\n";
        let s = header_span(text);
        assert_eq!(&text[s], "[[design.structures]]");
        assert_eq!(header_span("a = 1\n"), 0..0);
    }
}
