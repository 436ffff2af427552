//! μ-bound solver times (criterion): Perron, Osborne, the optimal-D bound and the D–G
//! bound on complex Gaussian matrices with k scalar blocks, the structures SLICOT AB13MD
//! handles (k complex 1×1 blocks, k real 1×1 blocks). `cargo bench --bench mu_bounds`.
//! The ratio against AB13MD on the same matrices, measured in one run, comes from
//! benches/compare_ab13md.sh.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use faer::Mat;
use hsv_synth::linalg::{c64, CMat};
use hsv_synth::mu::{dscale, mixed, osborne, perron, Block, BlockStructure, MuSettings};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr_free::gaussian;

mod rand_distr_free {
    use rand::Rng;
    /// A standard normal by Box–Muller (no extra dependency).
    pub fn gaussian(rng: &mut impl Rng) -> f64 {
        let (u, v): (f64, f64) = (rng.gen_range(f64::EPSILON..1.0), rng.gen());
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }
}

fn gaussian_matrix(k: usize, seed: u64) -> CMat {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    Mat::from_fn(k, k, |_, _| {
        c64::new(gaussian(&mut rng), gaussian(&mut rng))
    })
}

fn bench(c: &mut Criterion) {
    let settings = MuSettings::default();
    let mut g = c.benchmark_group("mu_bounds");
    g.sample_size(10);
    for k in [3usize, 14, 23, 50, 100] {
        let q = gaussian_matrix(k, k as u64);
        let complex = BlockStructure::new(vec![Block::ComplexScalar { repeat: 1 }; k]).unwrap();
        let real = BlockStructure::new(vec![Block::RealScalar { repeat: 1 }; k]).unwrap();
        g.bench_with_input(BenchmarkId::new("perron_complex", k), &k, |b, _| {
            b.iter(|| perron::perron(q.as_ref(), &complex, &settings, None).unwrap())
        });
        g.bench_with_input(BenchmarkId::new("osborne_complex", k), &k, |b, _| {
            b.iter(|| osborne::osborne(q.as_ref(), &complex, &settings, None).unwrap())
        });
        if k <= 50 {
            g.bench_with_input(BenchmarkId::new("optimal_d_complex", k), &k, |b, _| {
                b.iter(|| dscale::upper_complex(q.as_ref(), &complex, &settings, None).unwrap())
            });
            g.bench_with_input(BenchmarkId::new("dg_real", k), &k, |b, _| {
                b.iter(|| mixed::upper_mixed(q.as_ref(), &real, &settings, None).unwrap())
            });
        }
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
