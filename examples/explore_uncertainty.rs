use hsv_synth::model::log_grid;
use hsv_synth::problem::Problem;
use hsv_synth::uncertainty::*;
use std::path::Path;
use std::time::Instant;
fn main() {
    let pr = Problem::load(Path::new("problems/mach8_flex.toml")).unwrap();
    let sc = SignalScaling::scaled(&pr);
    let om = log_grid(0.01, 1000.0, 500);
    let t = Instant::now();
    let only = AdditiveSettings {
        per_parameter: false,
        per_group: false,
        ..Default::default()
    };
    let a = additive_bounds(&pr.plant, &sc, &om, &only).unwrap();
    println!("total only: {:?}", t.elapsed());
    let t = Instant::now();
    let set = AdditiveSettings {
        refine: Some(RefineSettings::default()),
        ..Default::default()
    };
    let a2 = additive_bounds(&pr.plant, &sc, &om, &set).unwrap();
    println!("all sources + refine: {:?}", t.elapsed());
    println!(
        "peak {:?} sampled-only peak {:?}",
        a2.total.peak(&om),
        a.total.peak(&om)
    );
    for r in &a2.refinement.as_ref().unwrap().points {
        println!(
            "refine {:.3} {:.4} -> {:.4} ({:.2} dB) evals {}",
            r.omega_rad_s, r.sampled, r.refined, r.raise_db, r.evaluations
        );
    }
    println!(
        "max raise {:.3} dB",
        a2.refinement.as_ref().unwrap().max_raise_db
    );
    for s in a2.sources() {
        let (w, v) = s.peak(&om);
        println!("{:>12} peak {:.3} rad/s {:.2} dB", s.name, w, db(v));
    }
    println!("warnings {:?}", a2.warnings);
    let deltas: Vec<Vec<f64>> = a.total.samples.iter().map(|s| s.delta.clone()).collect();
    let r = rigid_bounds(&pr.plant, &pr.rigid_states, &sc, &om, &deltas, 0.2).unwrap();
    let at = |w: f64| {
        om.iter()
            .enumerate()
            .min_by(|x, y| (x.1 - w).abs().total_cmp(&(y.1 - w).abs()))
            .unwrap()
            .0
    };
    for w in [0.1, 1.0, 2.0, 5.0, 10.0, 17.6, 18.0, 40.0, 60.0, 100.0] {
        let k = at(w);
        println!(
            "ω {:7.3}: G {:7.2} total {:7.2} rigid {:7.2} p+r {:7.2} cs {:7.2}",
            om[k],
            db(a.sigma_nominal[k]),
            db(a.total.sigma[k]),
            db(r.sigma_rigid_error[k]),
            db(r.sigma_param_plus_rigid[k]),
            db(r.sigma_control_power[k])
        );
    }
    for f in [Factorization::Separate, Factorization::Joint] {
        let t = Instant::now();
        let l = LftModel::build(&pr.plant, &sc, f).unwrap();
        println!(
            "{:?}: {:?} total {} recon {:.2e}",
            f,
            l.structure().iter().map(|b| b.size).collect::<Vec<_>>(),
            l.total_size(),
            l.max_reconstruction_error()
        );
        for b in &l.blocks {
            println!(
                "   {} {:?}",
                b.name,
                b.reconstruction
                    .iter()
                    .map(|r| (r.matrix, r.rank, r.relative_error, r.equilibrated_error))
                    .collect::<Vec<_>>()
            );
        }
        let le = l.linearization_error(&pr.plant, &deltas, &om).unwrap();
        println!(
            "  linerr {:.4} at ω {:.3} sample {}  ({:?})",
            le.max_relative,
            le.at_omega_rad_s,
            le.at_sample,
            t.elapsed()
        );
    }
    let st = assumptions::delta_a_stability(&pr.plant, &sc, &deltas).unwrap();
    println!("{st:?}");
    let pc: Vec<_> = a2.all_samples().map(|s| s.unstable_poles).collect();
    println!(
        "nominal unstable {} sample counts min {:?} max {:?}",
        a2.nominal_unstable_poles,
        pc.iter().min(),
        pc.iter().max()
    );
}
