//! `check`: parse and validate, then the plant's size, its poles (value, frequency,
//! damping, stability), the number of unstable poles, the parameters with range and the
//! ranks of their Jacobians, the exact LFT's repetitions per parameter beside the
//! first-order sizes, the rigid-body model, and the nominal closed loop with the problem's
//! controller, if it has one: as the text `hsv-synth check` prints ([`summary`]) and as
//! data ([`report`]).

use crate::error::Error;
use crate::model::{Pole, Stability};
use crate::problem::Problem;
use crate::uncertainty::SignalScaling;
use serde_json::{json, Value};
use std::fmt::Write as _;

/// What `check` finds, as data: the keys `problem` and `plant` of report.json (same
/// shapes), then `parameters` (name, range, group, multiplier, Jacobian ranks of ∂A, ∂B,
/// ∂C, ∂D, and the separate-factorization block size), `rigid` (the residualized states
/// and the rigid-body model's poles), `controller` (the nominal closed loop with the
/// file's `[controller]`), `design` (the structures, the default one), `warnings`, and
/// `summary`, the text `hsv-synth check` prints.
pub fn report(problem: &Problem, unscaled: bool) -> Result<Value, Error> {
    let plant = problem.plant.nominal();
    let poles_json = |p: &[Pole]| {
        p.iter()
            .map(|p| json!({"re": p.re, "im": p.im}))
            .collect::<Vec<_>>()
    };
    let unstable = |p: &[Pole]| {
        p.iter()
            .filter(|p| p.stability == Stability::Unstable)
            .count()
    };
    let poles = plant.poles()?;
    let jac = problem.plant.jacobians()?;
    let parameters: Vec<Value> = problem
        .plant
        .parameters()
        .iter()
        .zip(&jac)
        .map(|(p, j)| {
            let r = j.ranks();
            json!({
                "name": p.name, "range": p.range, "group": p.group, "multiplier": p.multiplier,
                "description": p.description, "jacobian_ranks": r, "block_size": r.iter().sum::<usize>(),
            })
        })
        .collect();
    let rigid = if problem.rigid_states.is_empty() {
        Value::Null
    } else {
        let names: Vec<&str> = problem.rigid_states.iter().map(|s| s.as_str()).collect();
        let r = plant.residualize(&names)?;
        let rp = r.poles()?;
        json!({"residualize": names, "states": r.n_states(), "poles": poles_json(&rp), "unstable_poles": unstable(&rp)})
    };
    let controller = match &problem.controller {
        None => Value::Null,
        Some(c) => {
            let cl = crate::uncertainty::closed_loop_poles(plant, &c.feedback())?;
            json!({
                "description": c.description,
                "K1": crate::linalg::to_rows(c.K1.as_ref()),
                "K2": crate::linalg::to_rows(c.K2.as_ref()),
                "nominal_closed_loop": {"stable": cl.stable, "unstable_poles": cl.unstable, "poles": poles_json(&cl.poles)},
            })
        }
    };
    let design = problem.design.as_ref().map(|d| {
        json!({
            "default_structure": d.default_structure().name,
            "structures": d.structures.iter().map(|s| s.name.as_str()).collect::<Vec<_>>(),
        })
    });
    Ok(json!({
        "problem": {
            "name": problem.name,
            "path": problem.path.display().to_string(),
            "seed": problem.seed,
            "scaling": SignalScaling::from_problem(problem, unscaled),
        },
        "plant": {
            "states": plant.n_states(),
            "inputs": plant.n_inputs(),
            "outputs": plant.n_outputs(),
            "poles": poles_json(&poles),
            "unstable_poles": unstable(&poles),
        },
        "parameters": parameters,
        "rigid": rigid,
        "controller": controller,
        "design": design,
        "warnings": problem.warnings.iter().map(|w| w.to_string()).collect::<Vec<_>>(),
        "summary": summary(problem, unscaled)?,
    }))
}

fn stability(p: &Pole) -> &'static str {
    match p.stability {
        Stability::Stable => "stable",
        Stability::Marginal => "marginal",
        Stability::Unstable => "UNSTABLE",
    }
}

fn pole_table(out: &mut String, poles: &[Pole]) {
    let _ = writeln!(
        out,
        "  {:>3}  {:>12}  {:>12}  {:>12}  {:>9}  stability",
        "#", "real", "imag", "ω (rad/s)", "damping"
    );
    for (k, p) in poles.iter().enumerate() {
        let _ = writeln!(
            out,
            "  {:>3}  {:>12.5}  {:>12.5}  {:>12.5}  {:>9.4}  {}",
            k + 1,
            p.re,
            p.im,
            p.omega_rad_s,
            p.damping,
            stability(p)
        );
    }
}

/// A number for a table column: fixed point where that shows it, else exponent form.
fn num(x: f64) -> String {
    if x == 0.0 || (1e-3..1e5).contains(&x.abs()) {
        format!("{x:.5}")
    } else {
        format!("{x:.4e}")
    }
}

fn bound(x: f64) -> String {
    if x.is_finite() {
        num(x)
    } else if x > 0.0 {
        "∞".into()
    } else {
        "−∞".into()
    }
}

/// The `[design]` structures: elements, parameter counts and bounds, and the nominal
/// closed-loop spectral abscissa at the initial values.
fn design_summary(
    out: &mut String,
    problem: &Problem,
    d: &crate::problem::design::DesignSpec,
) -> Result<(), Error> {
    use crate::synthesis::{dk::stabilize::abscissa_at, TunableStructure};
    let plant = problem.nominal_scaled()?;
    let _ = writeln!(
        out,
        "\ndesign structures ({}; default `{}`, stabilization margin {} rad/s, {} random starts)",
        d.structures.len(),
        d.default_structure().name,
        d.settings.stabilization_margin_rad_s,
        d.settings.random_starts
    );
    let outputs = |ix: &[usize], names: &[crate::problem::Signal]| {
        ix.iter()
            .map(|&i| names[i].name.as_str())
            .collect::<Vec<_>>()
            .join(", ")
    };
    for spec in &d.structures {
        let s = TunableStructure::from_spec(spec, &problem.inputs, &problem.outputs)?;
        let x = s.initial();
        let (alpha, _, _) = abscissa_at(&plant, &s, &x, &[])?;
        let _ = writeln!(
            out,
            "\n  structure `{}`: {} elements, {} parameters ({} tuned), {} controller states",
            s.name,
            s.elements.len(),
            s.n_coordinates(),
            s.n_free(),
            s.order()
        );
        if !spec.description.is_empty() {
            let _ = writeln!(out, "    {}", spec.description);
        }
        for e in &spec.elements {
            let _ = writeln!(
                out,
                "    {:<14} {}  {:<12} [{}] → {}",
                e.name,
                e.loop_kind.as_str(),
                e.kind.as_str(),
                outputs(&e.inputs, &problem.outputs),
                outputs(&e.outputs, &problem.inputs),
            );
        }
        let _ = writeln!(
            out,
            "    {:<40} {:>12} {:>12} {:>12}  fixed",
            "parameter (physical units)", "initial", "lower", "upper"
        );
        for c in s.coordinates() {
            let (lo, hi) = (c.map.to_physical(c.lower), c.map.to_physical(c.upper));
            let (lo, hi) = if lo <= hi { (lo, hi) } else { (hi, lo) };
            let _ = writeln!(
                out,
                "    {:<40} {:>12} {:>12} {:>12}  {}",
                c.label,
                num(c.map.to_physical(c.initial)),
                bound(lo),
                bound(hi),
                if c.fixed { "yes" } else { "" }
            );
        }
        if alpha.is_finite() {
            let _ = writeln!(
                out,
                "    nominal closed loop at the initial values: spectral abscissa {alpha:.5} rad/s ({})",
                if alpha < 0.0 { "stable" } else { "UNSTABLE" }
            );
        } else {
            let _ = writeln!(
                out,
                "    nominal closed loop at the initial values: ill posed (I − D_k D singular)"
            );
        }
        tracking_limits(out, problem, &plant, spec)?;
    }
    Ok(())
}

/// The RHP zeros and poles of a structure's tracked channel (the outputs its K2 elements
/// read, to the inputs they drive, scaled signals), of the loop at each plant input
/// through the structure's feedback blend, what they imply for every stabilizing
/// controller, and the stated requirements they rule out
/// ([`crate::synthesis::limits`]).
fn tracking_limits(
    out: &mut String,
    problem: &Problem,
    plant: &crate::model::StateSpace,
    spec: &crate::problem::design::StructureSpec,
) -> Result<(), Error> {
    let limits = crate::synthesis::limits::structure_limits(problem, plant, spec)?;
    let names = |ix: &[usize], s: &[crate::problem::Signal]| {
        ix.iter()
            .map(|&i| s[i].name.as_str())
            .collect::<Vec<_>>()
            .join(", ")
    };
    let values = |v: &[crate::linalg::c64]| {
        v.iter()
            .map(|p| num(p.norm()))
            .collect::<Vec<_>>()
            .join(", ")
    };
    match &limits.tracked {
        None => {}
        Some(Err(why)) => {
            let _ = writeln!(out, "    tracked channel: {why}");
        }
        Some(Ok(c)) => {
            let _ = writeln!(
                out,
                "    tracked channel [{}] → [{}] (scaled): RHP poles [{}], RHP zeros [{}]",
                names(&c.inputs, &problem.inputs),
                names(&c.outputs, &problem.outputs),
                values(&c.rhp_poles),
                values(&c.zeros.iter().map(|l| l.zero.value()).collect::<Vec<_>>()),
            );
            for (l, along) in c.zeros.iter().zip(&c.along_zero) {
                zero_lines(out, problem, c, l, along);
            }
        }
    }
    for l in &limits.loops {
        if let Some(why) = &l.unavailable {
            let _ = writeln!(
                out,
                "    loop at {}: no zeros ({why})",
                problem.inputs[l.input].name
            );
            continue;
        }
        let _ = writeln!(
            out,
            "    loop at {} through the structure's blend (initial values, other loops open): RHP poles [{}], RHP zeros [{}]{}",
            problem.inputs[l.input].name,
            values(&l.rhp_poles),
            values(&l.zeros.iter().map(|z| z.zero.value()).collect::<Vec<_>>()),
            if l.peak_sensitivity_bound > 1.0 {
                format!(
                    "; ‖S‖∞ ≥ {}, so its disk margin ≤ {} dB",
                    num(l.peak_sensitivity_bound),
                    num(l.disk_margin_ceiling_db)
                )
            } else {
                String::new()
            }
        );
    }
    for u in &limits.unreachable {
        let _ = writeln!(
            out,
            "    UNREACHABLE together: {} ({})",
            u.requirements.join(" and "),
            u.why
        );
    }
    Ok(())
}

/// The lines of one RHP zero of the tracked channel.
fn zero_lines(
    out: &mut String,
    problem: &Problem,
    c: &crate::synthesis::limits::ChannelLimits,
    l: &crate::model::limits::ZeroLimit,
    along: &[f64],
) {
    let z = &l.zero;
    let direction = z
        .output_direction
        .iter()
        .map(|y| num(y.re))
        .collect::<Vec<_>>()
        .join(", ");
    let _ = writeln!(
        out,
        "      zero {}: output direction ({direction}); bandwidth ≲ {} rad/s; ‖S‖∞ ≥ {}",
        num(z.re),
        num(l.bandwidth_limit_rad_s),
        num(l.peak_sensitivity_bound())
    );
    let undershoot = l.undershoot_for_settling(LIMIT_SETTLING_TIME_S, LIMIT_SETTLING_BAND);
    if z.im != 0.0 || undershoot < MATERIAL_UNDERSHOOT {
        return;
    }
    for (k, &o) in c.outputs.iter().enumerate() {
        let excursion = l.excursion_for_ideal_step(k);
        // with no other tracked output along the zero's direction, nothing can make up
        // the zero: a step cannot rise at once at all
        let rising = if excursion.is_finite() {
            format!(
                "rising at once, it moves the other tracked outputs ≥ {} scale units",
                num(excursion)
            )
        } else {
            "no other tracked output lies along this zero's direction, so it cannot rise at once"
                .into()
        };
        let _ = writeln!(
            out,
            "        a step of {}: {rising}; with them held, settling in {LIMIT_SETTLING_TIME_S} s within ±{} % it undershoots ≥ {} %",
            problem.outputs[o].name,
            100.0 * LIMIT_SETTLING_BAND,
            num(100.0 * undershoot)
        );
    }
    for (j, a) in along.iter().enumerate() {
        if !c.inputs.contains(&j) && *a > OUTSIDE_COUPLING_NOTE {
            let _ = writeln!(
                out,
                "        input {} outside the channel reaches along this zero's direction ({} of its effect): the bounds bind a controller only as far as it leaves that input still",
                problem.inputs[j].name,
                num(*a)
            );
        }
    }
}

/// The settling time and band the undershoot limit is quoted for (a fast short-period
/// response: MIL-F-8785C-like settling of a few seconds).
const LIMIT_SETTLING_TIME_S: f64 = 5.0;
const LIMIT_SETTLING_BAND: f64 = 0.05;
/// Undershoot limits below this fraction are not printed (a fast zero's limit for a
/// settling time of seconds is round-off small).
const MATERIAL_UNDERSHOOT: f64 = 0.01;

/// An input outside the tracked channel whose effect at z lies along y_z by more than this
/// fraction is named: driving it from the references can move the zero's constraint.
const OUTSIDE_COUPLING_NOTE: f64 = 0.01;

/// The exact LFT's repetitions per parameter: as built, after the exact (Kalman)
/// reduction, after any further reduction, beside the first-order block sizes; or why the
/// file has none.
fn exact_lft_summary(out: &mut String, problem: &Problem, unscaled: bool) {
    use crate::uncertainty::{build_exact_lft, ExactLftSettings, SignalScaling};
    let scaling = SignalScaling::from_problem(problem, unscaled);
    let r = match build_exact_lft(&problem.plant, &scaling, &ExactLftSettings::default()) {
        Ok((_, r)) => r,
        Err(e) => {
            let _ = writeln!(out, "\nexact LFT: none ({e})");
            return;
        }
    };
    let _ = writeln!(
        out,
        "\nexact LFT F_u(M, Δ), Δ = diag(δ_i I_r_i): repetitions r_i per parameter ([analysis] lft = \"{}\" is used by analyze and design)",
        problem.analysis.lft.as_str()
    );
    let _ = writeln!(
        out,
        "  {:<12} {:>6} {:>7} {:>8}  {:>11} {:>9}",
        "name", "built", "Kalman", "reduced", "first order", "separate"
    );
    for p in &r.repetitions {
        let _ = writeln!(
            out,
            "  {:<12} {:>6} {:>7} {:>8}  {:>11} {:>9}",
            p.parameter, p.built, p.kalman, p.reduced, p.first_order_joint, p.first_order_separate
        );
    }
    let sum = |f: fn(&crate::uncertainty::exact_lft::Repetitions) -> usize| -> usize {
        r.repetitions.iter().map(f).sum()
    };
    let _ = writeln!(
        out,
        "  {:<12} {:>6} {:>7} {:>8}  {:>11} {:>9}",
        "total",
        r.total_built,
        sum(|p| p.kalman),
        r.total_reduced,
        sum(|p| p.first_order_joint),
        sum(|p| p.first_order_separate)
    );
    let _ = writeln!(
        out,
        "  built: one set of channels per entry ({}); Kalman: the exact n-D reduction; reduced: after further reduction ({}); first order: seed Eq. (8) joint / separate factorization",
        match &r.word_order {
            Some(o) => format!("polynomial entries in sorted words, output side first: {}", o.join(", ")),
            None => "along each expression's tape".into(),
        },
        match r.further_tolerance {
            Some(t) => format!("threshold {t:.0e} kept"),
            None => "none kept".into(),
        }
    );
    let _ = writeln!(
        out,
        "  reconstruction error {:.1e} (entrywise relative, at {} vertices and random points of the box)",
        r.reconstruction_error, r.checked_points
    );
}

/// The text `check` prints (also used by tests).
pub fn summary(problem: &Problem, unscaled: bool) -> Result<String, Error> {
    let mut out = String::new();
    let plant = problem.plant.nominal();
    let _ = writeln!(
        out,
        "problem   {} ({})",
        problem.name,
        problem.path.display()
    );
    if !problem.description.is_empty() {
        let _ = writeln!(out, "          {}", problem.description);
    }
    let _ = writeln!(
        out,
        "plant     {} states, {} inputs, {} outputs",
        plant.n_states(),
        plant.n_inputs(),
        plant.n_outputs()
    );
    let sig = |s: &[crate::problem::Signal], scaled: bool| {
        s.iter()
            .map(|x| {
                let unit = if x.unit.is_empty() { "-" } else { &x.unit };
                if scaled && !unscaled {
                    format!("{} [{}] ×{}", x.name, unit, x.scale)
                } else {
                    format!("{} [{}]", x.name, unit)
                }
            })
            .collect::<Vec<_>>()
            .join(", ")
    };
    let _ = writeln!(out, "  states  {}", sig(&problem.states, false));
    let _ = writeln!(out, "  inputs  {}", sig(&problem.inputs, true));
    let _ = writeln!(out, "  outputs {}", sig(&problem.outputs, true));
    let _ = writeln!(
        out,
        "  scaling {}",
        if unscaled {
            "none (--unscaled): physical units"
        } else {
            "G_s = S_out⁻¹ G S_in with the scales above (×scale)"
        }
    );

    let poles = plant.poles()?;
    let unstable = poles
        .iter()
        .filter(|p| p.stability == Stability::Unstable)
        .count();
    let _ = writeln!(out, "\nopen-loop poles ({} unstable)", unstable);
    pole_table(&mut out, &poles);
    let _ = writeln!(out, "unstable poles: {unstable}");

    let params = problem.plant.parameters();
    let jac = problem.plant.jacobians()?;
    let _ = writeln!(out, "\nuncertain parameters ({})", params.len());
    let _ = writeln!(
        out,
        "  {:<12} {:>7}  {:<6} {:<10} {:>3} {:>3} {:>3} {:>3}  {:>6}  description",
        "name", "range", "group", "multiplier", "∂A", "∂B", "∂C", "∂D", "block"
    );
    let mut total = 0;
    for (p, j) in params.iter().zip(&jac) {
        let r = j.ranks();
        let size: usize = r.iter().sum();
        total += size;
        let _ = writeln!(
            out,
            "  {:<12} {:>6.1}%  {:<6} {:<10} {:>3} {:>3} {:>3} {:>3}  {:>6}  {}",
            p.name,
            100.0 * p.range,
            p.group,
            p.multiplier,
            r[0],
            r[1],
            r[2],
            r[3],
            size,
            p.description
        );
    }
    let _ = writeln!(
        out,
        "  Jacobian ranks of ∂(A,B,C,D)/∂δ_i (seed Eq. (6)); block = repeated real scalar size when A, B, C, D are factored separately (seed Fig. 4), total {total}"
    );

    exact_lft_summary(&mut out, problem, unscaled);

    if !problem.rigid_states.is_empty() {
        let names: Vec<&str> = problem.rigid_states.iter().map(|s| s.as_str()).collect();
        let rigid = plant.residualize(&names)?;
        let rp = rigid.poles()?;
        let ru = rp
            .iter()
            .filter(|p| p.stability == Stability::Unstable)
            .count();
        let _ = writeln!(
            out,
            "\nrigid-body model: residualize {} → {} states ({} unstable poles)",
            names.join(", "),
            rigid.n_states(),
            ru
        );
        pole_table(&mut out, &rp);
    }
    if let Some(c) = &problem.controller {
        let cl = crate::uncertainty::closed_loop_poles(plant, &c.feedback())?;
        let abscissa = cl
            .poles
            .iter()
            .map(|p| p.re)
            .fold(f64::NEG_INFINITY, f64::max);
        let _ = writeln!(
            out,
            "\ncontroller: u = −K1 y + K2 (r − y), K1, K2 {}×{} in physical units\n  {}",
            c.K1.nrows(),
            c.K1.ncols(),
            c.description
        );
        let _ = writeln!(
            out,
            "nominal closed loop (u = −(K1 + K2) y): {} unstable, spectral abscissa {:.5}",
            cl.unstable, abscissa
        );
        pole_table(&mut out, &cl.poles);
    }
    if let Some(d) = &problem.design {
        design_summary(&mut out, problem, d)?;
    }
    let a = &problem.analysis;
    let _ = writeln!(
        out,
        "\nanalysis grid: {} frequencies ({} for μ), {:.3e} to {:.3e} rad/s; {} samples; control power ±{:.0}%",
        a.omega_points,
        a.mu_points,
        a.omega_min_rad_s,
        a.omega_max_rad_s,
        a.samples,
        100.0 * a.control_power_uncertainty
    );
    Ok(out)
}
