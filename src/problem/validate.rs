//! Validation of a problem file: TOML → [`RawProblem`] → [`Problem`]. Every check that
//! fails returns an [`InputError`] at the span of the offending value.

#![allow(non_snake_case)]

use super::fields::{check_identifier, list, matrix, span, R};
use super::location::{InputError, Source};
use super::schema::{RawProblem, RawSignal, SpannedMatrix};
use super::{AnalysisSettings, CertifyOn, Controller, LftChoice, Problem, Signal};
use crate::model::expr::{ExprError, SymbolTable};
use crate::model::expr_lft::{expr_lft, LftVariable};
use crate::model::{EntryDependence, MatrixName, Parameter, ParametricPlant, StateSpace};
use faer::Mat;
use std::collections::HashMap;
use std::ops::Range;
use toml::Spanned;

/// Name of the entry's nominal value inside dependence expressions.
pub const NOMINAL_NAME: &str = "X0";

/// |expr(δ = 0) − X0| must be within this × max(1, |X0|): an expression must reproduce
/// the nominal model.
const NOMINAL_MATCH_TOLERANCE: f64 = 1e-9;

pub fn validate(src: &Source<'_>) -> R<Problem> {
    let raw: RawProblem = toml::from_str(src.text).map_err(|e| toml_error(src, &e))?;

    let meta = raw.problem.get_ref();
    let name = meta.name.get_ref().trim().to_string();
    if name.is_empty() {
        return Err(src.error(
            span(&meta.name),
            "problem.name",
            "the problem name must not be empty",
        ));
    }
    let seed = match &meta.seed {
        None => 0,
        Some(s) if *s.get_ref() >= 0 => *s.get_ref() as u64,
        Some(s) => {
            return Err(src.error(
                span(s),
                "problem.seed",
                format!("seed must be an integer ≥ 0, got {}", s.get_ref()),
            ))
        }
    };

    let states = signals(src, "states", &raw.states, false)?;
    let inputs = signals(src, "inputs", &raw.inputs, true)?;
    let outputs = signals(src, "outputs", &raw.outputs, true)?;
    let (n, m, p) = (states.len(), inputs.len(), outputs.len());

    let plant = raw.plant.get_ref();
    let A = matrix(src, "plant.A", &plant.A, n, n, "states × states")?;
    let B = matrix(src, "plant.B", &plant.B, n, m, "states × inputs")?;
    let C = matrix(src, "plant.C", &plant.C, p, n, "outputs × states")?;
    let D = matrix(src, "plant.D", &plant.D, p, m, "outputs × inputs")?;
    let names = |s: &[Signal]| s.iter().map(|x| x.name.clone()).collect::<Vec<_>>();
    let nominal =
        StateSpace::with_names(A, B, C, D, names(&states), names(&inputs), names(&outputs))
            .map_err(|e| src.error(span(&raw.plant), "plant", e.to_string()))?;

    // parameters
    let mut parameters: Vec<Parameter> = Vec::new();
    let mut parameter_spans = Vec::new();
    for (k, rp) in raw.parameters.iter().enumerate() {
        let r = rp.get_ref();
        let field = |f: &str| format!("parameters[{}].{f}", k + 1);
        let pname = r.name.get_ref().clone();
        check_identifier(src, &r.name, &field("name"), "parameter name")?;
        if let Some(prev) = parameters.iter().position(|q| q.name == pname) {
            let (line, _) = src.line_col(parameter_spans[prev]);
            return Err(src.error(
                span(&r.name),
                field("name"),
                format!("parameter `{pname}` is declared twice (first at line {line}); names must be unique"),
            ));
        }
        let mult = r.multiplier.get_ref().clone();
        check_identifier(src, &r.multiplier, &field("multiplier"), "multiplier name")?;
        if mult == NOMINAL_NAME {
            return Err(src.error(span(&r.multiplier), field("multiplier"), format!("`{NOMINAL_NAME}` is reserved for an entry's nominal value; choose another multiplier name")));
        }
        if let Some(q) = parameters.iter().find(|q| q.multiplier == mult) {
            return Err(src.error(
                span(&r.multiplier),
                field("multiplier"),
                format!("multiplier `{mult}` is already used by parameter `{}`; each parameter needs its own", q.name),
            ));
        }
        let range = *r.range.get_ref();
        if !(range.is_finite() && range > 0.0 && range < 1.0) {
            return Err(src.error(
                span(&r.range),
                field("range"),
                format!("range is the half-width as a fraction of nominal and must lie strictly between 0 and 1 (0.1 for ±10 %), got {range}"),
            ));
        }
        let group = match &r.group {
            Some(g) if g.get_ref().trim().is_empty() => return Err(src.error(
                span(g),
                field("group"),
                "group must not be empty (for example \"p1\"); leave it out for the default group",
            )),
            Some(g) if ["nan", "inf", "infinity"].iter().any(|w| g.get_ref().trim().eq_ignore_ascii_case(w)) => return Err(src.error(
                span(g),
                field("group"),
                format!("group \"{}\" reads as a number (not a number or infinity) in the reports: choose another name (for example \"p1\")", g.get_ref().trim()),
            )),
            Some(g) => g.get_ref().trim().to_string(),
            None => "default".to_string(),
        };
        parameters.push(Parameter {
            name: pname,
            description: match &r.description {
                // free text, printed as written: a description that reads as a non-finite
                // number would pass for one in every report
                Some(d) if d
                    .get_ref()
                    .split(|c: char| !(c.is_ascii_alphanumeric() || "._-+".contains(c)))
                    .any(|w| {
                        let w = w.trim_start_matches(['-', '+']);
                        ["nan", "inf", "infinity"].iter().any(|x| w.eq_ignore_ascii_case(x))
                    }) =>
                {
                    return Err(src.error(
                        span(d),
                        field("description"),
                        format!("description \"{}\" has a word that reads as a number (not a number or infinity) in the reports: reword it", d.get_ref()),
                    ))
                }
                Some(d) => d.get_ref().clone(),
                None => String::new(),
            },
            multiplier: mult,
            range,
            group,
        });
        parameter_spans.push(span(&r.name).start);
    }

    // definitions and the symbol table: variables are the multipliers, then X0
    let mut variables: Vec<String> = parameters.iter().map(|q| q.multiplier.clone()).collect();
    variables.push(NOMINAL_NAME.to_string());
    let mut def_spans: HashMap<String, (Range<usize>, Range<usize>)> = HashMap::new();
    let mut defs = Vec::new();
    for (k, v) in &raw.definitions {
        let key = k.get_ref().clone();
        if variables.contains(&key) {
            return Err(src.error(
                span(k),
                format!("definitions.{key}"),
                format!("`{key}` is already a parameter multiplier or the reserved `{NOMINAL_NAME}`; a definition needs a name of its own"),
            ));
        }
        def_spans.insert(key.clone(), (span(k), span(v)));
        defs.push((key, v.get_ref().clone()));
    }
    let table = SymbolTable::new(&variables, &defs).map_err(|e| {
        let name = e
            .definition()
            .map(str::to_string)
            .or_else(|| match e.innermost() {
                ExprError::DuplicateDefinition { name }
                | ExprError::DefinitionShadowsVariable { name }
                | ExprError::InvalidName { name, .. } => Some(name.clone()),
                ExprError::Cycle { cycle, .. } => cycle.first().cloned(),
                _ => None,
            });
        match name.as_ref().and_then(|n| def_spans.get(n).map(|s| (n, s))) {
            Some((n, (key_span, value_span))) => {
                let at = match e.location() {
                    Some(loc)
                        if e.definition().is_some()
                            || matches!(e.innermost(), ExprError::Cycle { .. }) =>
                    {
                        value_span.start + 1 + loc.offset
                    }
                    _ => key_span.start,
                };
                src.error(at..at, format!("definitions.{n}"), e.to_string())
            }
            None => src.error(0..0, "definitions", e.to_string()),
        }
    })?;

    // dependence rules
    let mut owner: HashMap<(MatrixName, usize, usize), usize> = HashMap::new();
    let mut entries: Vec<EntryDependence> = Vec::new();
    // the rule each entry comes from, for locating exact-LFT errors
    let mut rule_of_entry: Vec<usize> = Vec::new();
    for (k, rr) in raw.dependence.iter().enumerate() {
        let r = rr.get_ref();
        let field = |f: &str| format!("dependence[{}].{f}", k + 1);
        let (which, row_names, col_names, row_kind, col_kind) = match r.matrix.get_ref().as_str() {
            "A" => (MatrixName::A, &states, &states, "state", "state"),
            "B" => (MatrixName::B, &states, &inputs, "state", "input"),
            "C" => (MatrixName::C, &outputs, &states, "output", "state"),
            "D" => (MatrixName::D, &outputs, &inputs, "output", "input"),
            other => {
                return Err(src.error(
                    span(&r.matrix),
                    field("matrix"),
                    format!("matrix must be one of \"A\", \"B\", \"C\", \"D\", got \"{other}\""),
                ))
            }
        };
        let rows = signal_indices(src, &r.rows, row_names, row_kind, &field("rows"))?;
        let cols = signal_indices(src, &r.cols, col_names, col_kind, &field("cols"))?;
        let text = r.expr.get_ref();
        let expr = table.compile(text).map_err(|e| {
            let at = span(&r.expr).start + 1 + e.location().map_or(0, |l| l.offset);
            src.error(at..at, field("expr"), e.to_string())
        })?;
        for &i in &rows {
            for &j in &cols {
                if let Some(prev) = owner.insert((which, i, j), k) {
                    return Err(src.error(
                        span(&r.rows),
                        field("rows"),
                        format!(
                            "entry {}({}, {}) is already given by dependence[{}]; each entry may depend on the parameters through one rule only",
                            which.as_str(), row_names[i].name, col_names[j].name, prev + 1
                        ),
                    ));
                }
                let x0 = match which {
                    MatrixName::A => nominal.a()[(i, j)],
                    MatrixName::B => nominal.b()[(i, j)],
                    MatrixName::C => nominal.c()[(i, j)],
                    MatrixName::D => nominal.d()[(i, j)],
                };
                let mut vars = vec![1.0; parameters.len()];
                vars.push(x0);
                let v = expr.eval_checked(&vars).map_err(|e| {
                    src.error(
                        span(&r.expr),
                        field("expr"),
                        format!(
                            "at the nominal point (all δ = 0) for {}({}, {}): {e}",
                            which.as_str(),
                            row_names[i].name,
                            col_names[j].name
                        ),
                    )
                })?;
                if (v - x0).abs() > NOMINAL_MATCH_TOLERANCE * x0.abs().max(1.0) {
                    return Err(src.error(
                        span(&r.expr),
                        field("expr"),
                        format!(
                            "at the nominal point (all δ = 0) this gives {v} for {}({}, {}), but the nominal plant has {x0}; a dependence must reproduce the nominal model (write it in terms of X0)",
                            which.as_str(), row_names[i].name, col_names[j].name
                        ),
                    ));
                }
                rule_of_entry.push(k);
                entries.push(EntryDependence {
                    matrix: which,
                    row: i,
                    col: j,
                    expr: expr.clone(),
                });
            }
        }
    }

    // warnings: parameters nothing depends on
    let mut warnings = Vec::new();
    for (i, q) in parameters.iter().enumerate() {
        if !entries.iter().any(|e| e.expr.depends_on().contains(&i)) {
            warnings.push(src.error(
                parameter_spans[i]..parameter_spans[i],
                format!("parameters[{}]", i + 1),
                format!("no matrix entry depends on parameter `{}` (multiplier `{}`): its Jacobians are zero", q.name, q.multiplier),
            ));
        }
    }

    // rigid-body model
    let mut rigid_states = Vec::new();
    if let Some(rigid) = &raw.rigid {
        for (k, s) in rigid.get_ref().residualize.get_ref().iter().enumerate() {
            let field = format!("rigid.residualize[{}]", k + 1);
            let name = s.get_ref();
            if !states.iter().any(|x| &x.name == name) {
                return Err(src.error(
                    span(s),
                    field,
                    format!(
                        "unknown state `{name}`; valid states are: {}",
                        list(&states)
                    ),
                ));
            }
            if rigid_states.contains(name) {
                return Err(src.error(span(s), field, format!("state `{name}` is listed twice")));
            }
            rigid_states.push(name.clone());
        }
        if rigid_states.len() == states.len() {
            return Err(src.error(
                span(&rigid.get_ref().residualize),
                "rigid.residualize",
                "residualizing every state leaves no dynamics; keep at least one state",
            ));
        }
    }

    let analysis = analysis_settings(src, &raw)?;
    if analysis.lft == LftChoice::Exact {
        exact_lft_check(
            src,
            &raw,
            &def_spans,
            &nominal,
            &parameters,
            &entries,
            &rule_of_entry,
        )?;
    }

    let controller = match &raw.controller {
        None => None,
        Some(rc) => {
            let r = rc.get_ref();
            let gain = |which: &str, g: &Option<SpannedMatrix>| match g {
                Some(g) => matrix(
                    src,
                    &format!("controller.{which}"),
                    g,
                    m,
                    p,
                    "inputs × outputs",
                ),
                None => Ok(Mat::zeros(m, p)),
            };
            let K1 = gain("K1", &r.K1)?;
            let K2 = gain("K2", &r.K2)?;
            let description = r.description.get_ref().trim().to_string();
            if description.is_empty() {
                return Err(src.error(
                    span(&r.description),
                    "controller.description",
                    "say where the gains come from (script and command), so that they can be reproduced",
                ));
            }
            Some(Controller {
                K1,
                K2,
                description,
            })
        }
    };

    let design = super::validate_design::design(src, raw.design.as_ref(), &inputs, &outputs)?;

    Ok(Problem {
        path: src.path.to_path_buf(),
        name,
        description: meta.description.clone(),
        seed,
        states,
        inputs,
        outputs,
        plant: ParametricPlant::new(nominal, parameters, entries),
        rigid_states,
        analysis,
        controller,
        design,
        warnings,
    })
}

fn signals(
    src: &Source<'_>,
    kind: &str,
    raw: &Spanned<Vec<Spanned<RawSignal>>>,
    scaled: bool,
) -> R<Vec<Signal>> {
    if raw.get_ref().is_empty() {
        return Err(src.error(
            span(raw),
            kind,
            format!("at least one entry of [[{kind}]] is required"),
        ));
    }
    let mut out: Vec<Signal> = Vec::new();
    for (k, s) in raw.get_ref().iter().enumerate() {
        let s = s.get_ref();
        let field = |f: &str| format!("{kind}[{}].{f}", k + 1);
        check_identifier(src, &s.name, &field("name"), "signal name")?;
        let name = s.name.get_ref().clone();
        if out.iter().any(|x| x.name == name) {
            return Err(src.error(
                span(&s.name),
                field("name"),
                format!("`{name}` is used twice in [[{kind}]]; names must be unique"),
            ));
        }
        let scale = match &s.scale {
            None => 1.0,
            Some(_) if !scaled => return Err(src.error(
                span(s.scale.as_ref().unwrap()),
                field("scale"),
                "states carry no scale: only inputs and outputs are scaled (G_s = S_out⁻¹ G S_in)",
            )),
            Some(v) => {
                let x = *v.get_ref();
                if !(x.is_finite() && x > 0.0) {
                    return Err(src.error(span(v), field("scale"), format!("scale must be a finite number > 0 (the largest expected change of the signal), got {x}")));
                }
                x
            }
        };
        // a unit that reads as a non-finite number would pass for one in every report
        if ["nan", "inf", "infinity"]
            .iter()
            .any(|w| s.unit.trim().eq_ignore_ascii_case(w))
        {
            return Err(src.error(
                span(&s.name),
                field("unit"),
                format!("unit \"{}\" reads as a number (not a number or infinity) in the reports: write the physical unit (for example \"rad/s\"), or leave it out", s.unit),
            ));
        }
        out.push(Signal {
            name,
            unit: s.unit.clone(),
            scale,
        });
    }
    Ok(out)
}

fn signal_indices(
    src: &Source<'_>,
    names: &Spanned<Vec<Spanned<String>>>,
    signals: &[Signal],
    kind: &str,
    field: &str,
) -> R<Vec<usize>> {
    if names.get_ref().is_empty() {
        return Err(src.error(span(names), field, format!("list at least one {kind} name")));
    }
    let mut out = Vec::new();
    for s in names.get_ref() {
        let name = s.get_ref();
        match signals.iter().position(|x| &x.name == name) {
            Some(i) if out.contains(&i) => {
                return Err(src.error(span(s), field, format!("{kind} `{name}` is listed twice")))
            }
            Some(i) => out.push(i),
            None => {
                return Err(src.error(
                    span(s),
                    field,
                    format!(
                        "unknown {kind} `{name}`; valid {kind}s here are: {}",
                        list(signals)
                    ),
                ))
            }
        }
    }
    Ok(out)
}

fn analysis_settings(src: &Source<'_>, raw: &RawProblem) -> R<AnalysisSettings> {
    let mut a = AnalysisSettings::default();
    let Some(ra) = &raw.analysis else {
        return Ok(a);
    };
    let r = ra.get_ref();
    if let Some(v) = &r.omega_min_rad_s {
        a.omega_min_rad_s = *v.get_ref();
        if !(a.omega_min_rad_s.is_finite() && a.omega_min_rad_s > 0.0) {
            return Err(src.error(span(v), "analysis.omega_min_rad_s", format!("the lowest frequency must be a finite number > 0 rad/s (the grid is logarithmic), got {}", a.omega_min_rad_s)));
        }
    }
    if let Some(v) = &r.omega_max_rad_s {
        a.omega_max_rad_s = *v.get_ref();
        if !(a.omega_max_rad_s.is_finite() && a.omega_max_rad_s > a.omega_min_rad_s) {
            return Err(src.error(
                span(v),
                "analysis.omega_max_rad_s",
                format!(
                    "the highest frequency must be finite and above omega_min_rad_s = {}, got {}",
                    a.omega_min_rad_s, a.omega_max_rad_s
                ),
            ));
        }
    } else if a.omega_max_rad_s <= a.omega_min_rad_s {
        return Err(src.error(
            span(ra),
            "analysis.omega_min_rad_s",
            format!(
                "omega_min_rad_s must be below the default omega_max_rad_s = {}",
                a.omega_max_rad_s
            ),
        ));
    }
    let count = |v: &Spanned<i64>, field: &str, what: &str, lo: i64, hi: i64| -> R<usize> {
        let x = *v.get_ref();
        if !(lo..=hi).contains(&x) {
            return Err(src.error(
                span(v),
                field,
                format!("{what} must be between {lo} and {hi}, got {x}"),
            ));
        }
        Ok(x as usize)
    };
    if let Some(v) = &r.omega_points {
        let what = "the number of frequencies";
        a.omega_points = count(v, "analysis.omega_points", what, 2, 1_000_000)?;
    }
    if let Some(v) = &r.mu_points {
        let what = "the number of μ frequencies";
        a.mu_points = count(v, "analysis.mu_points", what, 2, 100_000)?;
    }
    if let Some(v) = &r.samples {
        let what = "the number of samples (the seed uses 200)";
        a.samples = count(v, "analysis.samples", what, 1, 10_000_000)?;
    }
    if let Some(v) = &r.control_power_uncertainty {
        let x = *v.get_ref();
        if !(x.is_finite() && x > 0.0 && x < 1.0) {
            return Err(src.error(
                span(v),
                "analysis.control_power_uncertainty",
                format!("must lie strictly between 0 and 1 (0.2 for ±20 %), got {x}"),
            ));
        }
        a.control_power_uncertainty = x;
    }
    if let Some(v) = &r.lft {
        a.lft = match v.get_ref().as_str() {
            "exact" => LftChoice::Exact,
            "first_order" => LftChoice::FirstOrder,
            other => {
                return Err(src.error(
                    span(v),
                    "analysis.lft",
                    format!("lft must be \"exact\" (the default: the LFT equals the plant over the whole box) or \"first_order\" (the seed's linearization, Eqs. (6)–(8)), got \"{other}\""),
                ))
            }
        };
    }
    if let Some(v) = &r.certify {
        a.certify = match v.get_ref().as_str() {
            "axis" => CertifyOn::Axis,
            "grid" => CertifyOn::Grid,
            other => {
                return Err(src.error(
                    span(v),
                    "analysis.certify",
                    format!("certify must be \"axis\" (the default: μ bounded over the whole frequency axis by D–G scalings held over intervals) or \"grid\" (μ at the grid's frequencies and refined peaks only), got \"{other}\""),
                ))
            }
        };
    }
    Ok(a)
}

/// Under `[analysis] lft = "exact"`, every entry needs an exact LFT
/// ([`crate::model::expr_lft`]): the first that has none is a located error at the step
/// that prevents it (in the rule's `expr`, or in the definition that holds it).
fn exact_lft_check(
    src: &Source<'_>,
    raw: &RawProblem,
    def_spans: &HashMap<String, (Range<usize>, Range<usize>)>,
    nominal: &StateSpace,
    parameters: &[Parameter],
    entries: &[EntryDependence],
    rule_of_entry: &[usize],
) -> R<()> {
    for (e, &k) in entries.iter().zip(rule_of_entry) {
        let x0 = match e.matrix {
            MatrixName::A => nominal.a()[(e.row, e.col)],
            MatrixName::B => nominal.b()[(e.row, e.col)],
            MatrixName::C => nominal.c()[(e.row, e.col)],
            MatrixName::D => nominal.d()[(e.row, e.col)],
        };
        let vars: Vec<LftVariable> = parameters
            .iter()
            .enumerate()
            .map(|(i, q)| LftVariable::Multiplier {
                parameter: i,
                range: q.range,
            })
            .chain([LftVariable::Constant(x0)])
            .collect();
        if let Err(reason) = expr_lft(&e.expr, &vars) {
            let offset = reason.location().offset;
            let (at, field) = match reason
                .definition()
                .and_then(|d| def_spans.get(d).map(|s| (d, s)))
            {
                Some((d, (_, value))) => (value.start + 1 + offset, format!("definitions.{d}")),
                None => (
                    span(&raw.dependence[k].get_ref().expr).start + 1 + offset,
                    format!("dependence[{}].expr", k + 1),
                ),
            };
            let (rows, cols) = match e.matrix {
                MatrixName::A => ("states", "states"),
                MatrixName::B => ("states", "inputs"),
                MatrixName::C => ("outputs", "states"),
                MatrixName::D => ("outputs", "inputs"),
            };
            return Err(src.error(
                at..at,
                field,
                format!(
                    "entry {}({}, {}) of dependence[{}] ({} × {}, 1-based) has no exact LFT: {reason}; write it as a polynomial or a quotient whose denominator stays away from zero over the box, or set [analysis] lft = \"first_order\" to use the seed's first-order LFT",
                    e.matrix.as_str(), e.row + 1, e.col + 1, k + 1, rows, cols
                ),
            ));
        }
    }
    Ok(())
}

/// A TOML or schema error, located, with the field guessed from the text at the span.
fn toml_error(src: &Source<'_>, e: &toml::de::Error) -> InputError {
    let at = e.span().unwrap_or(0..0);
    let field = super::validate_design::field_at(src.text, at.start)
        .unwrap_or_else(|| field_at(src.text, at.start));
    let mut message = e.message().trim().to_string();
    if message.contains("expected a borrowed string") {
        // what serde's `Spanned` says of a table that has no span of its own
        message = "this table is written with dotted keys (or only implied by a sub-table header), which this field does not accept: write it inline (`key = { .. }`) or under its own [header]".to_string();
    }
    if let Some(rest) = message.strip_prefix("missing field ") {
        message = format!(
            "missing required field or section {rest}; see problems/mach8_flex.toml for a complete example"
        );
    }
    src.error(at, field, message)
}

/// The dotted key at a byte offset: the last table header above it plus the key on its line.
fn field_at(text: &str, offset: usize) -> String {
    let offset = offset.min(text.len());
    let mut header = String::new();
    let mut key = String::new();
    let mut pos = 0;
    for line in text.split_inclusive('\n') {
        let t = line.trim();
        if pos > offset {
            break;
        }
        if t.starts_with('[') {
            header = t.trim_matches(|c| c == '[' || c == ']').trim().to_string();
            key.clear();
        } else if let Some((k, _)) = t.split_once('=') {
            let k = k.trim();
            if !k.is_empty()
                && k.chars()
                    .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-' || c == '.')
            {
                key = k.to_string();
            }
        }
        pos += line.len();
    }
    match (header.is_empty(), key.is_empty()) {
        (true, true) => String::new(),
        (true, false) => key,
        (false, true) => header,
        (false, false) => format!("{header}.{key}"),
    }
}
