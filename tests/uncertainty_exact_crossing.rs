//! Certificates that hold for the exact plant: on Mach 8 with the `[controller]` gain, μ(Q22)
//! on the exact LFT has a lower bound whose destabilizing δ (scaled to the box by 1/μ)
//! gives the EXACT plant's closed loop — rebuilt here from the parametric plant and the
//! gain, not from the LFT — an eigenvalue at jω_peak.

use hsv_synth::problem::Problem;
use hsv_synth::uncertainty::{
    analyze, closed_loop_poles, AnalysisSettings, Factorization, SignalScaling,
};
use std::path::Path;

#[test]
fn exact_plant_at_the_lower_bounds_delta_has_an_eigenvalue_at_j_omega_peak() {
    let mut pr = Problem::load(Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/problems/mach8_flex.toml"
    )))
    .unwrap();
    // the open-loop sampling is not what this test is about: keep it small
    pr.analysis.samples = 4;
    pr.analysis.omega_points = 40;
    let a = analyze(
        &pr,
        &AnalysisSettings {
            seed: 0,
            unscaled: false,
            refine: false,
        },
        &|_| {},
    )
    .unwrap();
    let cl = a.closed_loop.as_ref().unwrap();
    assert_eq!(cl.lft_used, Factorization::Exact, "exact is the default");
    let exact = cl.exact.as_ref().unwrap();
    let w = exact.mu.peak.omega_rad_s;
    let lower = exact.mu.peak.bounds.lower;
    assert!(lower > 0.0);
    let delta = exact.worst_delta.clone().expect("a destabilizing δ");
    // δ lies in the box scaled by 1/μ_lower
    for (d, p) in delta.iter().zip(pr.plant.parameters()) {
        assert!(
            d.abs() <= p.range / lower * (1.0 + 1e-9),
            "{d} vs {}",
            p.range
        );
    }
    // independent rebuild of the exact closed loop at δ
    let scaling = SignalScaling::scaled(&pr);
    let k = pr.controller.as_ref().unwrap();
    let ks = k.scaled(&scaling.input, &scaling.output);
    let plant = scaling.apply(&pr.plant.at(&delta).unwrap()).unwrap();
    let poles = closed_loop_poles(&plant, &ks.feedback()).unwrap();
    let nearest = poles
        .poles
        .iter()
        .map(|p| p.re.hypot(p.im - w))
        .fold(f64::INFINITY, f64::min);
    println!(
        "ω_peak {w} rad/s, μ lower {lower}, nearest closed-loop eigenvalue at {:.2e} relative",
        nearest / w
    );
    assert!(nearest / w < 1e-8, "{}", nearest / w);
    let crossing = exact.crossing.as_ref().unwrap();
    assert!(crossing.relative_distance < 1e-8);
    // the first-order LFT's lower bound makes no such claim for the exact plant
    assert!(cl.first_order.crossing.is_none());
}
