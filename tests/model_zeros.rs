//! Transmission zeros and directions (src/model/zeros.rs) against closed forms, and the
//! Mach 8 tracked channel against the figures the design limits were set with.

use approx::assert_relative_eq;
use hsv_synth::linalg::from_rows;
use hsv_synth::model::StateSpace;
use hsv_synth::problem::Problem;

fn ss(a: &[Vec<f64>], b: &[Vec<f64>], c: &[Vec<f64>], d: &[Vec<f64>]) -> StateSpace {
    let n = a.len();
    StateSpace::new(
        from_rows(a, n),
        from_rows(b, b[0].len()),
        from_rows(c, n),
        from_rows(d, d[0].len()),
    )
    .unwrap()
}

/// G(s) = (s − 2)/((s + 1)(s + 3)) in controllable form: one zero, at 2.
#[test]
fn siso_zero_in_closed_form() {
    // s² + 4s + 3: A = [0 1; −3 −4], B = [0; 1], C = [−2 1]
    let g = ss(
        &[vec![0.0, 1.0], vec![-3.0, -4.0]],
        &[vec![0.0], vec![1.0]],
        &[vec![-2.0, 1.0]],
        &[vec![0.0]],
    );
    let z = g.transmission_zeros().unwrap();
    assert_eq!(z.len(), 1);
    assert_relative_eq!(z[0].re, 2.0, epsilon = 1e-12);
    assert_eq!(z[0].im, 0.0);
    assert!(z[0].is_rhp());
    assert!(z[0].residual < 1e-12, "σ_min(G(z)) = {}", z[0].residual);
}

/// G(s) = [1/(s+1), 2/(s+3); 1/(s+1), 1/(s+1)]: det G = (1 − s)/((s+1)²(s+3)), so one
/// zero at s = 1, where G(1) = [½ ½; ½ ½] and both directions are (1, −1)/√2 up to sign.
#[test]
fn mimo_zero_and_directions_in_closed_form() {
    let g = ss(
        &[
            vec![-1.0, 0.0, 0.0],
            vec![0.0, -3.0, 0.0],
            vec![0.0, 0.0, -1.0],
        ],
        &[vec![1.0, 0.0], vec![0.0, 1.0], vec![0.0, 1.0]],
        &[vec![1.0, 2.0, 0.0], vec![1.0, 0.0, 1.0]],
        &[vec![0.0, 0.0], vec![0.0, 0.0]],
    );
    let z = g.transmission_zeros().unwrap();
    assert_eq!(z.len(), 1, "{z:?}");
    assert_relative_eq!(z[0].re, 1.0, epsilon = 1e-10);
    let h = std::f64::consts::FRAC_1_SQRT_2;
    for dir in [&z[0].output_direction, &z[0].input_direction] {
        assert_relative_eq!(dir[0].re.abs(), h, epsilon = 1e-10);
        assert_relative_eq!(dir[1].re, -dir[0].re, epsilon = 1e-10);
        assert!(dir[0].im.abs() < 1e-12 && dir[1].im.abs() < 1e-12);
    }
}

#[test]
fn mach8_tracked_channel_has_its_rhp_zeros_and_poles() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/problems/mach8_flex.toml");
    let problem = Problem::load(std::path::Path::new(path)).unwrap();
    let g = problem.nominal_scaled().unwrap();
    let input = |n: &str| g.input_index(n).unwrap();
    let output = |n: &str| g.output_index(n).unwrap();
    let channel = g
        .channel(
            &[input("delta_pitch"), input("mdot_f")],
            &[output("alpha_m"), output("M")],
        )
        .unwrap();
    let zeros = channel.transmission_zeros().unwrap();
    let rhp: Vec<f64> = zeros.iter().filter(|z| z.is_rhp()).map(|z| z.re).collect();
    // the figures the design limits were set with (three significant digits)
    let expected = [0.0745, 9.09, 623.0];
    assert_eq!(rhp.len(), expected.len(), "{rhp:?}");
    for (z, e) in rhp.iter().zip(expected) {
        assert_relative_eq!(*z, e, max_relative = 1e-3);
    }
    for z in &zeros {
        assert!(
            z.residual < 1e-8,
            "σ_min(G(z)) = {} at {}",
            z.residual,
            z.re
        );
    }
    let slow = zeros.iter().find(|z| z.is_rhp()).unwrap();
    assert_relative_eq!(slow.output_direction[0].re, 0.975, epsilon = 1e-3);
    assert_relative_eq!(slow.output_direction[1].re, 0.223, epsilon = 1e-3);
    let rhp_poles: Vec<f64> = channel
        .pole_directions()
        .unwrap()
        .iter()
        .filter(|p| p.re > 0.0)
        .map(|p| p.re)
        .collect();
    assert_eq!(rhp_poles.len(), 2, "{rhp_poles:?}");
    assert_relative_eq!(rhp_poles[0], 0.168, max_relative = 3e-3);
    assert_relative_eq!(rhp_poles[1], 1.462, max_relative = 1e-3);
    // an ideal α step needs a Mach excursion of 0.975/0.223 ≈ 4.4 scale units
    let limits = hsv_synth::model::limits::rhp_limits(&channel).unwrap();
    assert_relative_eq!(
        limits[0].excursion_for_ideal_step(0),
        0.9749 / 0.2228,
        max_relative = 1e-3
    );
    // the diffuser A_d, outside the channel, reaches along y_z: the constraint binds only
    // controllers that keep A_d out of the tracking path
    let whole = g
        .channel(&[0, 1, 2], &[output("alpha_m"), output("M")])
        .unwrap();
    let along = hsv_synth::model::limits::outside_coupling(&whole, slow).unwrap();
    assert!(
        along[input("delta_pitch")] < 1e-4 && along[input("mdot_f")] < 1e-4,
        "{along:?}"
    );
    assert!(along[input("A_d")] > 0.5, "{along:?}");
}

/// G(s) = (s − 2)/((s + 1)(s + 3)) under integral control u = k_i/s (r − y), k_i = −0.5
/// (closed loop s³ + 4s² + 2.5s + 1, stable): the step response simulated by RK4 obeys
/// the interpolation constraint ∫ e^{−2t} y dt = 0 and undershoots at least as much as
/// the settling-time bound says.
#[test]
fn interpolation_and_undershoot_bound_on_a_simulated_step() {
    use hsv_synth::model::limits::rhp_limits;
    let g = ss(
        &[vec![0.0, 1.0], vec![-3.0, -4.0]],
        &[vec![0.0], vec![1.0]],
        &[vec![-2.0, 1.0]],
        &[vec![0.0]],
    );
    let limits = rhp_limits(&g).unwrap();
    assert_eq!(limits.len(), 1);
    let z = limits[0].zero.re;
    assert_relative_eq!(limits[0].bandwidth_limit_rad_s, 1.0, epsilon = 1e-12);
    // states: plant x1, x2 and the integrator of e = 1 − y
    let ki = -0.5;
    let f = |x: [f64; 3]| {
        let y = -2.0 * x[0] + x[1];
        let u = ki * x[2];
        [x[1], -3.0 * x[0] - 4.0 * x[1] + u, 1.0 - y]
    };
    let (dt, steps) = (1e-3, 60_000);
    let (mut x, mut t) = ([0.0; 3], 0.0);
    let (mut integral, mut lowest) = (0.0, 0.0_f64);
    let mut ys = Vec::with_capacity(steps + 1);
    let out = |x: [f64; 3]| -2.0 * x[0] + x[1];
    for _ in 0..steps {
        let y0 = out(x);
        let add =
            |a: [f64; 3], b: [f64; 3], h: f64| [a[0] + h * b[0], a[1] + h * b[1], a[2] + h * b[2]];
        let k1 = f(x);
        let k2 = f(add(x, k1, dt / 2.0));
        let k3 = f(add(x, k2, dt / 2.0));
        let k4 = f(add(x, k3, dt));
        for i in 0..3 {
            x[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
        let y1 = out(x);
        integral += 0.5 * dt * ((-z * t).exp() * y0 + (-z * (t + dt)).exp() * y1);
        t += dt;
        lowest = lowest.min(y1);
        ys.push((t, y1));
    }
    assert!(integral.abs() < 1e-6, "∫ e^(−zt) y dt = {integral}");
    let band = 0.05;
    let settle = ys
        .iter()
        .rev()
        .find(|(_, y)| (y - 1.0).abs() > band)
        .map(|p| p.0)
        .unwrap();
    let bound = limits[0].undershoot_for_settling(settle, band);
    assert!(
        -lowest >= bound,
        "undershoot {} below the bound {bound}",
        -lowest
    );
}

/// SISO (φ = 0): ‖S‖∞ ≥ |z + p| / |z − p|; G = (s − 2)/((s − 1)(s + 3)) gives 3.
#[test]
fn siso_peak_sensitivity_bound_in_closed_form() {
    use hsv_synth::model::limits::rhp_limits;
    // (s − 1)(s + 3) = s² + 2s − 3: A = [0 1; 3 −2], C = [−2 1]
    let g = ss(
        &[vec![0.0, 1.0], vec![3.0, -2.0]],
        &[vec![0.0], vec![1.0]],
        &[vec![-2.0, 1.0]],
        &[vec![0.0]],
    );
    let limits = rhp_limits(&g).unwrap();
    assert_eq!(limits.len(), 1);
    let s = &limits[0].sensitivity;
    assert_eq!(s.len(), 1);
    assert_relative_eq!(s[0].0.re, 1.0, epsilon = 1e-10);
    assert!(s[0].1.abs() < 1e-6, "φ = {}°", s[0].1);
    assert_relative_eq!(s[0].2, 3.0, epsilon = 1e-9);
}
