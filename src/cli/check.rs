//! `hsv-synth check P.toml`: parse and validate, then print the plant's size, its poles
//! (value, frequency, damping, stability), the number of unstable poles, the parameters
//! with range and the ranks of their Jacobians, the rigid-body model, and the nominal
//! closed loop with the problem's controller, if it has one.

use crate::error::Error;
use crate::model::{Pole, Stability};
use crate::problem::Problem;
use std::fmt::Write as _;
use std::path::Path;

pub fn run(path: &Path, unscaled: bool) -> Result<(), Error> {
    let problem = Problem::load(path)?;
    for w in &problem.warnings {
        eprintln!("warning: {w}");
    }
    print!("{}", summary(&problem, unscaled)?);
    Ok(())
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
