//! Timing of the μ bounds on repeated real scalar structures (not a test; numbers go to
//! stderr). `cargo run --release --example mu_perf -- [random|sweep|both] [N_FREQ]`.
//! `lmi` compares the D–G bound of each method with the clarabel LMI optimum on (1).
//! Environment: `MU_UPPER=bfgs|centers` picks the upper-bound method (default: the
//! crate's default), `RAYON_NUM_THREADS` the pool size, `MU_TAKE=K` keeps only the first K
//! frequencies of (2)'s grid (its spacing unchanged, for shorter timing runs),
//! `MU_SKIP_LOWER=1` leaves the lower bound out, `MU_SKIP_COMPLEX=1` the optimal complex-D
//! search (`MuSettings::skip_complex`), `MU_RTOL` sets the centers' `rel_tol`,
//! `MU_REAL=1` makes (2)'s A, B, C, D real (a physical system: Q(−jω) = conj Q(jω)),
//! `MU_TIMES=1` prints the mean solve time of (2)'s cold and warm-started points,
//! `MU_PATH` sets the centers' `path_factor`, `MU_FROM=K` starts (2)'s grid at point K,
//! `MU_RESTARTS` sets the lower bound's random restarts, `MU_CHUNK` the sweep's chunk
//! length (`MuSettings::sweep_chunk`), `MU_RESWEEP=1` times the sweep once more,
//! warm-started from the first on the same Q (as a D–K loop sweeps again).
//!
//! (1) a random 23×23 complex Q with real blocks [11, 1, 1, 5, 5]: all bounds, cold;
//! (2) Q(jω) = C (jωI − A)⁻¹ B + D, random stable A (n = 10), N_FREQ (default 1000)
//!     log-spaced frequencies, warm-started sweep of the D–G and lower bounds.

use std::time::Instant;

use faer::linalg::solvers::Solve;
use hsv_synth::linalg::{c64, CMat};
use hsv_synth::mu::{mu_bounds, sweep, Block, BlockStructure, CentersSettings, MuSettings};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn rand_mat(rng: &mut ChaCha8Rng, r: usize, c: usize) -> CMat {
    CMat::from_fn(r, c, |_, _| {
        c64::new(rng.gen::<f64>() * 2.0 - 1.0, rng.gen::<f64>() * 2.0 - 1.0)
    })
}

fn structure() -> BlockStructure {
    BlockStructure::new(
        [11, 1, 1, 5, 5]
            .iter()
            .map(|&r| Block::RealScalar { repeat: r })
            .collect(),
    )
    .unwrap()
}

/// The settings of the method of centers (the MU_* variables below tune them).
fn centers(st: &mut MuSettings) -> &mut CentersSettings {
    st.upper_method
        .centers_mut()
        .expect("MU_WEIGHT etc. tune the method of centers: not with MU_UPPER=bfgs")
}

fn settings() -> MuSettings {
    let mut st = MuSettings::default();

    if let Ok(m) = std::env::var("MU_UPPER") {
        st.upper_method = m.parse().expect("MU_UPPER: bfgs or centers");
    }
    let env = |k: &str| std::env::var(k).ok().map(|v| v.parse::<f64>().unwrap());
    if let Some(v) = env("MU_WEIGHT") {
        centers(&mut st).weight = v;
    }
    if let Some(v) = env("MU_THETA") {
        centers(&mut st).theta = v;
    }
    if let Some(v) = env("MU_NTOL") {
        centers(&mut st).newton_tol = v;
    }
    if let Some(v) = env("MU_GBOUND") {
        centers(&mut st).g_bound = v;
    }
    if let Some(v) = env("MU_RTOL") {
        centers(&mut st).rel_tol = v;
    }
    if let Some(v) = env("MU_PATH") {
        centers(&mut st).path_factor = v;
    }
    if let Some(v) = env("MU_GAP") {
        centers(&mut st).start_gap = v;
    }
    if let Some(v) = env("MU_RESTARTS") {
        st.lower.restarts = v as usize;
    }
    if let Some(v) = env("MU_CHUNK") {
        st.sweep_chunk = v as usize;
    }
    st.skip_lower = std::env::var("MU_SKIP_LOWER").is_ok();
    st.skip_complex = std::env::var("MU_SKIP_COMPLEX").is_ok();
    st
}

fn random_case(st: &MuSettings) {
    let s = structure();
    for seed in 0..3u64 {
        let mut rng = ChaCha8Rng::seed_from_u64(100 + seed);
        let q = rand_mat(&mut rng, 23, 23);
        let t = Instant::now();
        let b = mu_bounds(q.as_ref(), &s, st, None).unwrap();
        eprintln!(
            "random seed {seed}: {:.3} s  lower {:.9} upper {:.9} complex {:.9} status {:?}",
            t.elapsed().as_secs_f64(),
            b.lower,
            b.upper,
            b.upper_complex,
            b.status
        );
    }
}

fn sweep_case(st: &MuSettings, nf: usize) {
    let s = structure();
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
    let re = |x: CMat| CMat::from_fn(x.nrows(), x.ncols(), |i, j| c64::new(x[(i, j)].re, 0.0));
    let (a, b, c, d) = if std::env::var("MU_REAL").is_ok() {
        (re(a), re(b), re(c), re(d))
    } else {
        (a, b, c, d)
    };
    let take = std::env::var("MU_TAKE").map_or(nf, |v| v.parse().unwrap());
    let from = std::env::var("MU_FROM").map_or(0, |v| v.parse().unwrap());
    let om: Vec<f64> = (from..nf.min(from + take))
        .map(|k| 10f64.powf(-1.0 + 3.0 * k as f64 / (nf.max(2) - 1) as f64))
        .collect();
    let nf = om.len();
    let qs: Vec<CMat> = om
        .iter()
        .map(|&w| {
            let mut jwa = CMat::from_fn(n, n, |i, j| -a[(i, j)]);
            for i in 0..n {
                jwa[(i, i)] += c64::new(0.0, w);
            }
            let x = jwa.partial_piv_lu().solve(&b);
            &(&c * &x) + &d
        })
        .collect();
    let t = Instant::now();
    let r = sweep(&om, &qs, &s, st, None).unwrap();
    let el = t.elapsed().as_secs_f64();
    if std::env::var("MU_RESWEEP").is_ok() {
        let t2 = Instant::now();
        let again = sweep(&om, &qs, &s, st, Some(&r)).unwrap();
        let moved = r
            .bounds
            .iter()
            .zip(&again.bounds)
            .map(|(a, b)| (b.upper / a.upper - 1.0).abs())
            .fold(0.0, f64::max);
        eprintln!(
            "again, warm-started from the first sweep: {:.3} s against {el:.3} s; upper bounds moved ≤ {moved:.1e}",
            t2.elapsed().as_secs_f64()
        );
    }
    let threads = rayon::current_num_threads();
    eprintln!(
        "sweep {nf} freq, {threads} threads: {el:.3} s total, {:.2} ms/freq/core; peak upper {:.9} at ω={:.4}",
        1e3 * el * threads as f64 / nf as f64,
        r.peak.bounds.upper,
        r.peak.omega_rad_s
    );
    let (mut gap, mut gsum) = (0.0f64, 0.0);
    for bb in &r.bounds {
        let g = (bb.upper - bb.lower) / bb.upper.max(1e-300);
        gap = gap.max(g);
        gsum += g;
    }
    eprintln!(
        "  (upper−lower)/upper: max {gap:.3e}, mean {:.3e}",
        gsum / r.bounds.len() as f64
    );
    if std::env::var("MU_TIMES").is_ok() {
        let (mut cold, mut warm, mut nc, mut nw) = (0.0, 0.0, 0, 0);
        for (k, bb) in r.bounds.iter().enumerate() {
            if k % st.sweep_chunk == 0 {
                cold += bb.solve_time_s;
                nc += 1;
            } else {
                warm += bb.solve_time_s;
                nw += 1;
            }
        }
        eprintln!(
            "  cold: {nc} pts {:.1} ms each; warm: {nw} pts {:.1} ms each",
            1e3 * cold / nc as f64,
            1e3 * warm / nw.max(1) as f64
        );
    }
    if let Ok(path) = std::env::var("MU_DUMP") {
        let mut out = String::new();
        for (w, bb) in om.iter().zip(&r.bounds) {
            out += &format!(
                "{w:.12e} {:.15e} {:.15e} {:.15e}\n",
                bb.lower, bb.upper, bb.upper_complex
            );
        }
        std::fs::write(path, out).unwrap();
    }
}

/// D–G by each method against the clarabel LMI optimum on the random case.
fn lmi_case() {
    use hsv_synth::mu::lmi::{upper_mixed_lmi, LmiMuSettings};
    use hsv_synth::mu::{mixed, UpperMethod};
    let s = structure();
    for seed in 0..3u64 {
        let mut rng = ChaCha8Rng::seed_from_u64(100 + seed);
        let q = rand_mat(&mut rng, 23, 23);
        let t = Instant::now();
        let l = upper_mixed_lmi(q.as_ref(), &s, &LmiMuSettings::default(), None).unwrap();
        let tl = t.elapsed().as_secs_f64();
        let mut line = format!("seed {seed}: LMI {:.10} ({tl:.2} s)", l.bound);
        for (name, m) in [
            ("centers", settings().upper_method),
            ("bfgs", UpperMethod::Bfgs(Default::default())),
        ] {
            let st = MuSettings {
                upper_method: m,
                ..settings()
            };
            let t = Instant::now();
            let e = mixed::upper_mixed(q.as_ref(), &s, &st, None).unwrap();
            line += &format!(
                "  {name} {:.10} (rel {:+.2e}, {:.2} s)",
                e.bound,
                (e.bound - l.bound) / l.bound,
                t.elapsed().as_secs_f64()
            );
        }
        eprintln!("{line}");
    }
}

fn main() {
    if std::env::var("FAER_SEQ").is_ok() {
        faer::set_global_parallelism(faer::Par::Seq);
    }
    let mode = std::env::args().nth(1).unwrap_or_else(|| "both".into());
    let nf: usize = std::env::args()
        .nth(2)
        .map(|s| s.parse().unwrap())
        .unwrap_or(1000);
    let st = settings();
    if mode == "random" || mode == "both" {
        random_case(&st);
    }
    if mode == "lmi" {
        lmi_case();
    }
    if mode == "sweep" || mode == "both" {
        sweep_case(&st, nf);
    }
}
