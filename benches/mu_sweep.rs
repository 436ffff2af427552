//! A warm-started μ sweep (D–G upper and lower bounds) of a 23×23
//! Q(jω) = C (jωI − A)⁻¹ B + D, random stable A (n = 10), repeated real blocks
//! [11, 1, 1, 5, 5] (the shape of the seed's Eq. (8)), per upper-bound method, and with the
//! optimal complex-D search left out (`MuSettings::skip_complex`).
//! `cargo bench --bench mu_sweep`; the grid is short (32 frequencies) so a run stays
//! within minutes: the per-frequency cost is what to quote.

use criterion::{criterion_group, criterion_main, Criterion};
use faer::linalg::solvers::Solve;
use hsv_synth::linalg::{c64, CMat};
use hsv_synth::mu::{sweep, Block, BlockStructure, MuSettings, UpperMethod};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn rand_mat(rng: &mut ChaCha8Rng, r: usize, c: usize) -> CMat {
    CMat::from_fn(r, c, |_, _| {
        c64::new(rng.gen::<f64>() * 2.0 - 1.0, rng.gen::<f64>() * 2.0 - 1.0)
    })
}

fn problem(nf: usize) -> (Vec<f64>, Vec<CMat>, BlockStructure) {
    let s = BlockStructure::new(
        [11, 1, 1, 5, 5]
            .iter()
            .map(|&r| Block::RealScalar { repeat: r })
            .collect(),
    )
    .unwrap();
    let (p, m) = s.q_shape();
    let n = 10;
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut a = rand_mat(&mut rng, n, n);
    for i in 0..n {
        a[(i, i)] -= c64::new(2.0 * n as f64 / 3.0, 0.0);
    }
    let b = rand_mat(&mut rng, n, m);
    let c = rand_mat(&mut rng, p, n);
    let d = rand_mat(&mut rng, p, m) * faer::Scale(c64::new(0.1, 0.0));
    let om: Vec<f64> = (0..nf)
        .map(|k| 10f64.powf(-1.0 + 3.0 * k as f64 / (nf - 1) as f64))
        .collect();
    let qs = om
        .iter()
        .map(|&w| {
            let mut jwa = CMat::from_fn(n, n, |i, j| -a[(i, j)]);
            for i in 0..n {
                jwa[(i, i)] += c64::new(0.0, w);
            }
            &(&c * &jwa.partial_piv_lu().solve(&b)) + &d
        })
        .collect();
    (om, qs, s)
}

fn bench(c: &mut Criterion) {
    let (om, qs, s) = problem(32);
    let mut g = c.benchmark_group("mu_sweep_23x23_real_11_1_1_5_5_32freq");
    g.sample_size(10);
    for (name, method, skip_complex) in [
        ("centers", UpperMethod::default(), false),
        // only what the 2 s sweep target asked for: D–G and lower bounds (docs/performance.md)
        ("centers_skip_complex", UpperMethod::default(), true),
        ("bfgs", UpperMethod::Bfgs(Default::default()), false),
    ] {
        let st = MuSettings {
            upper_method: method,
            skip_complex,
            ..MuSettings::default()
        };
        g.bench_function(name, |b| b.iter(|| sweep(&om, &qs, &s, &st, None).unwrap()));
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
