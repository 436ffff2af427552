//! The LMI μ bounds (`src/mu/lmi.rs`): the margin LMI checked without solving, agreement
//! with the engine's optimal-D bound, theory identities, D–G ≤ optimal D with an
//! independent eigenvalue check, and SLICOT AB13MD reference values.
#![allow(non_snake_case)]

mod common;

use common::*;
use faer::linalg::solvers::DenseSolveCore;
use faer::Side;
use hsv_synth::linalg::{c64, CMat};
use hsv_synth::mu::lmi::{
    hermitian_block, lmi_bound, margin_lmi, upper_lmi, upper_mixed_lmi, LmiBound, LmiBoundKind,
    LmiMuSettings,
};
use hsv_synth::mu::{
    dscale, lower, mixed, mu_bounds, Block, BlockStructure, MuError, MuSettings, Scalings,
    SolveStatus, UpperBound, UpperMethod, WarmStart,
};
use rand::Rng;

fn lmi_settings() -> LmiMuSettings {
    LmiMuSettings::default()
}

/// Blocks (one per structure block) placed on Q's rows (`left`) or columns; a full block's
/// 1×1 entry becomes a multiple of the identity.
fn place(s: &BlockStructure, blocks: &[CMat], left: bool) -> CMat {
    let (r, c) = s.q_shape();
    let n = if left { r } else { c };
    let mut d = CMat::zeros(n, n);
    for (i, b) in s.blocks().iter().enumerate() {
        let range = if left { s.q_rows(i) } else { s.q_cols(i) };
        for x in 0..range.len() {
            for y in 0..range.len() {
                d[(range.start + x, range.start + y)] = if b.is_scalar() {
                    blocks[i][(x, y)]
                } else if x == y {
                    blocks[i][(0, 0)]
                } else {
                    c64::new(0.0, 0.0)
                };
            }
        }
    }
    d
}

fn herm_eigs(m: &CMat) -> Vec<f64> {
    let h = CMat::from_fn(m.nrows(), m.ncols(), |a, b| {
        (m[(a, b)] + m[(b, a)].conj()) * 0.5
    });
    h.self_adjoint_eigenvalues(Side::Lower).unwrap()
}

fn j_term(g: &CMat, q: &CMat) -> CMat {
    let gq = g * q;
    CMat::from_fn(gq.nrows(), gq.ncols(), |a, b| {
        c64::new(0.0, 1.0) * (gq[(a, b)] - gq[(b, a)].conj())
    })
}

/// The bound the returned scalings prove, recomputed here with dense algebra of our own:
/// σ̄(D_L Q D_R⁻¹) without G, √max(0, λ_max(D_R⁻ᴴ(Qᴴ X_L Q + j(GQ − QᴴG))D_R⁻¹)) with G.
fn recompute(q: &CMat, s: &BlockStructure, u: &UpperBound) -> f64 {
    let dl = place(s, &u.d.blocks, true);
    let dr = place(s, &u.d.blocks, false);
    let dri = dr.partial_piv_lu().inverse();
    match &u.g {
        None => sigma_max(&(&dl * q * &dri)),
        Some(g) => {
            let xl = dl.adjoint() * &dl;
            let lhs = q.adjoint() * &xl * q + j_term(&g.embed(s), q);
            let m = dri.adjoint() * &lhs * &dri;
            herm_eigs(&m).last().unwrap().max(0.0).sqrt()
        }
    }
}

/// λ_max(Qᴴ X_L Q + j(GQ − QᴴG) − β² X_R) relative to the size of its terms.
fn lmi_violation(q: &CMat, s: &BlockStructure, u: &UpperBound, beta: f64) -> f64 {
    let dl = place(s, &u.d.blocks, true);
    let dr = place(s, &u.d.blocks, false);
    let (xl, xr) = (dl.adjoint() * &dl, dr.adjoint() * &dr);
    let qxq = q.adjoint() * &xl * q;
    let jg = match &u.g {
        Some(g) => j_term(&g.embed(s), q),
        None => CMat::zeros(qxq.nrows(), qxq.ncols()),
    };
    let m = &qxq + &jg - &xr * faer::Scale(c64::new(beta * beta, 0.0));
    let scale = qxq.norm_l2() + jg.norm_l2() + beta * beta * xr.norm_l2();
    herm_eigs(&m).last().unwrap() / scale
}

fn complex_structure(rng: &mut rand_chacha::ChaCha8Rng) -> BlockStructure {
    loop {
        let s = rand_structure(rng, false);
        if !s.has_real() {
            return s;
        }
    }
}

// ---------------------------------------------------------------------------
// The margin LMI, without solving
// ---------------------------------------------------------------------------

/// For random X, G̃, s the LMI clarabel receives is F(x) = X_R − Q̃ᴴX_LQ̃ − j(G̃Q̃ − Q̃ᴴG̃) − sI
/// with Q̃ = Q/β, on a structure with every kind of block (repeated real and complex
/// scalars, a non-square full block).
#[test]
fn margin_lmi_is_the_scaled_dg_inequality() {
    let mut rng = rng(101);
    let s = BlockStructure::new(vec![
        Block::RealScalar { repeat: 2 },
        Block::ComplexScalar { repeat: 3 },
        Block::FullComplex { rows: 2, cols: 3 },
        Block::RealScalar { repeat: 1 },
    ])
    .unwrap();
    let (r, c) = s.q_shape();
    let q = rand_mat(&mut rng, r, c);
    let beta = 1.7;
    let qt = &q * faer::Scale(c64::new(1.0 / beta, 0.0));
    for kind in [LmiBoundKind::OptimalD, LmiBoundKind::MixedDG] {
        let m = margin_lmi(q.as_ref(), &s, beta, kind, &lmi_settings()).unwrap();
        assert_eq!(
            m.x_vars.iter().map(|v| v.len()).collect::<Vec<_>>(),
            [4, 9, 1, 1]
        );
        let n_g = m.g_vars.iter().flatten().count();
        assert_eq!(n_g, if kind == LmiBoundKind::MixedDG { 2 } else { 0 });
        let nv = m.problem.n_vars();
        for _ in 0..3 {
            let x: Vec<f64> = (0..nv).map(|_| rng.gen_range(-1.0..1.0)).collect();
            let xs: Vec<CMat> = m
                .x_vars
                .iter()
                .zip(s.blocks())
                .map(|(v, b)| hermitian_block(b.scaling_dim(), &x[v.clone()]))
                .collect();
            let gs: Vec<CMat> = m
                .g_vars
                .iter()
                .zip(s.blocks())
                .filter_map(|(v, b)| {
                    v.as_ref()
                        .map(|v| hermitian_block(b.scaling_dim(), &x[v.clone()]))
                })
                .collect();
            let (xl, xr) = (place(&s, &xs, true), place(&s, &xs, false));
            let mut want = &xr - qt.adjoint() * &xl * &qt;
            if !gs.is_empty() {
                let g = hsv_synth::mu::GScalings { blocks: gs.clone() }.embed(&s);
                want -= j_term(&g, &qt);
            }
            for k in 0..c {
                want[(k, k)] -= c64::new(x[m.s_var], 0.0);
            }
            let got = m.problem.lmis()[0].evaluate(&x);
            assert!((&got - &want).norm_max() < 1e-12, "{kind:?}");
            // the block constraints: X_i ⪰ 0 (and X_i ⪰ sI, −γI ⪯ G_i ⪯ γI for D–G) on
            // the repeated blocks; the 1×1 ones are linear inequalities
            let sv = x[m.s_var];
            let shift = |a: &CMat, d: f64| {
                a + &CMat::identity(a.nrows(), a.nrows()) * faer::Scale(c64::new(d, 0.0))
            };
            let gamma = lmi_settings().g_bound;
            let blocks: Vec<CMat> = if kind == LmiBoundKind::MixedDG {
                vec![
                    xs[0].clone(),
                    shift(&xs[0], -sv),
                    shift(&gs[0], gamma),
                    shift(&(-&gs[0]), gamma),
                    xs[1].clone(),
                    shift(&xs[1], -sv),
                ]
            } else {
                vec![xs[0].clone(), xs[1].clone()]
            };
            assert_eq!(m.problem.lmis().len(), 1 + blocks.len());
            for (l, want) in m.problem.lmis()[1..].iter().zip(&blocks) {
                assert!((&l.evaluate(&x) - want).norm_max() < 1e-14, "{kind:?}");
            }
            // Σ tr X_i = N
            let eq = &m.problem.equalities()[0];
            let tr: f64 = xs
                .iter()
                .map(|b| (0..b.nrows()).map(|k| b[(k, k)].re).sum::<f64>())
                .sum();
            let lhs: f64 = eq.coefficients.iter().map(|&(k, a)| a * x[k]).sum();
            assert!((lhs - tr).abs() < 1e-14 && eq.rhs == 7.0);
            // and clarabel's slack b − Ax of that cone is its real embedding
            let data = m.problem.to_clarabel();
            let blk = data.lmi_block(0).unwrap();
            let sl = data.slack(&x);
            let e = hsv_synth::lmi::svec::smat(&sl[blk.rows.clone()], 2 * c);
            let emb = hsv_synth::lmi::svec::embed(want.as_ref());
            assert!((&e - &emb).norm_max() < 1e-12);
        }
    }
}

#[test]
fn bad_input_is_an_error() {
    let s = BlockStructure::new(vec![Block::ComplexScalar { repeat: 2 }]).unwrap();
    let q = CMat::identity(3, 3);
    assert!(matches!(
        upper_lmi(q.as_ref(), &s, &lmi_settings(), None),
        Err(MuError::Dimension { .. })
    ));
    let q = CMat::identity(2, 2);
    assert!(matches!(
        margin_lmi(q.as_ref(), &s, 0.0, LmiBoundKind::OptimalD, &lmi_settings()),
        Err(MuError::Settings { field: "beta", .. })
    ));
    let mut st = lmi_settings();
    st.tol.rel = 0.0;
    assert!(matches!(
        upper_lmi(q.as_ref(), &s, &st, None),
        Err(MuError::Settings {
            field: "lmi.tol",
            ..
        })
    ));
    let mut st = lmi_settings();
    st.solver.max_iter = 0;
    assert!(matches!(
        upper_lmi(q.as_ref(), &s, &st, None),
        Err(MuError::Lmi(_))
    ));
}

// ---------------------------------------------------------------------------
// Against the engine and theory
// ---------------------------------------------------------------------------

/// The returned bound is what the returned scalings prove, to round-off, and the search
/// ended by its stopping rule.
fn check_certified(q: &CMat, s: &BlockStructure, b: &LmiBound, what: &str) {
    check_valid(q, s, b, what);
    assert_eq!(b.upper.status, SolveStatus::Converged, "{what}");
}

/// The returned bound is what the returned scalings prove, to round-off.
fn check_valid(q: &CMat, s: &BlockStructure, b: &LmiBound, what: &str) {
    let u = &b.upper;
    let rc = recompute(q, s, u);
    assert!(
        (rc - u.bound).abs() <= 1e-10 * u.bound.max(1e-300),
        "{what}: reported {} but the scalings give {rc}",
        u.bound
    );
    let v = lmi_violation(q, s, u, u.bound);
    assert!(
        v <= 1e-12 + 1e-14 * b.x_condition,
        "{what}: LMI violated by {v:e} (relative), cond X {:e}",
        b.x_condition
    );
    let allowed = 1e-12 + 1e-14 * b.x_condition;
    assert!(
        b.certificate_residual <= allowed,
        "{what}: residual {:e} (cond X {:e})",
        b.certificate_residual,
        b.x_condition
    );
    // D is normalised and upper triangular with a positive diagonal
    for d in &u.d.blocks {
        for j in 0..d.ncols() {
            assert!(
                d[(j, j)].re > 0.0 && d[(j, j)].im == 0.0,
                "{what}: D diagonal"
            );
            for i in j + 1..d.nrows() {
                assert_eq!(
                    d[(i, j)],
                    c64::new(0.0, 0.0),
                    "{what}: D not upper triangular"
                );
            }
        }
    }
    let last = u.d.blocks.last().unwrap();
    assert!((last[(0, 0)].re - 1.0).abs() < 1e-12 && last[(0, 0)].im == 0.0);
}

/// On small random problems (every kind of block, square and non-square full blocks) the
/// LMI optimal-D bound agrees with the engine's BFGS `dscale` bound to 1e-6 relative.
#[test]
fn optimal_d_agrees_with_the_engine() {
    let mut rng = rng(202);
    let engine = MuSettings::default();
    let mut worst: (f64, String) = (0.0, String::new());
    let (mut lmi_lower, mut eng_lower) = (0, 0);
    for case in 0..30 {
        let s = rand_structure(&mut rng, false);
        let (r, c) = s.q_shape();
        let q = rand_mat(&mut rng, r, c);
        let b = lmi_bound(
            q.as_ref(),
            &s,
            LmiBoundKind::OptimalD,
            &lmi_settings(),
            None,
        )
        .unwrap();
        check_certified(&q, &s, &b, &format!("case {case}"));
        let e = dscale::upper_complex(q.as_ref(), &s, &engine, None).unwrap();
        let rel = (b.upper.bound - e.bound) / e.bound;
        if b.upper.bound < e.bound {
            lmi_lower += 1;
        } else {
            eng_lower += 1;
        }
        if rel.abs() > worst.0 {
            worst = (
                rel.abs(),
                format!(
                    "case {case} {:?}: lmi {} engine {} ({} solves, {:?})",
                    s.blocks(),
                    b.upper.bound,
                    e.bound,
                    b.solves,
                    b.upper.status
                ),
            );
        }
    }
    eprintln!(
        "worst |lmi − engine|/engine = {:.2e}: {}; lmi lower in {lmi_lower}, engine in {eng_lower}",
        worst.0, worst.1
    );
    assert!(worst.0 <= 1e-6, "{}", worst.1);
}

/// One full block: inf_D σ̄(DQD⁻¹) = σ̄(Q), square or not.
#[test]
fn one_full_block_gives_sigma_max() {
    let mut rng = rng(203);
    for (rows, cols) in [(3, 3), (2, 4), (4, 1)] {
        let s = BlockStructure::new(vec![Block::FullComplex { rows, cols }]).unwrap();
        let q = rand_mat(&mut rng, cols, rows);
        let b = upper_lmi(q.as_ref(), &s, &lmi_settings(), None).unwrap();
        let sm = sigma_max(&q);
        assert!((b.bound - sm).abs() <= 1e-12 * sm, "{} vs {sm}", b.bound);
        // without real blocks the D–G bound is the optimal-D one, with no G
        let m = upper_mixed_lmi(q.as_ref(), &s, &lmi_settings(), None).unwrap();
        assert!(m.bound == b.bound && m.g.is_none());
    }
}

/// Complex structures with 2S + F ≤ 3, where μ equals the optimal-D bound: the LMI bound
/// meets the engine's lower bound within 1e-4.
#[test]
fn doyle_structures_meet_the_lower_bound() {
    let mut rng = rng(204);
    let size = |rng: &mut rand_chacha::ChaCha8Rng| 1 + rng.gen_range(0..3usize);
    let engine = MuSettings::default();
    let mut worst: f64 = 0.0;
    for k in 0..12 {
        let (a, b, c) = (size(&mut rng), size(&mut rng), size(&mut rng));
        let blocks = match k % 4 {
            0 => vec![
                Block::ComplexScalar { repeat: a },
                Block::FullComplex { rows: b, cols: b },
            ],
            1 => vec![
                Block::FullComplex { rows: a, cols: a },
                Block::FullComplex { rows: b, cols: b },
                Block::FullComplex { rows: c, cols: c },
            ],
            2 => vec![
                Block::FullComplex { rows: a, cols: b },
                Block::FullComplex { rows: c, cols: a },
            ],
            _ => vec![Block::ComplexScalar { repeat: a }],
        };
        let s = BlockStructure::new(blocks).unwrap();
        let (r, cc) = s.q_shape();
        let q = rand_mat(&mut rng, r, cc);
        let b = lmi_bound(
            q.as_ref(),
            &s,
            LmiBoundKind::OptimalD,
            &lmi_settings(),
            None,
        )
        .unwrap();
        check_certified(&q, &s, &b, &format!("{:?}", s.blocks()));
        let lb = lower::lower(q.as_ref(), &s, &engine, None).unwrap().bound;
        let rel = (b.upper.bound - lb) / b.upper.bound;
        assert!(
            rel >= -1e-9,
            "lower {lb} above the LMI bound {}",
            b.upper.bound
        );
        worst = worst.max(rel);
        assert!(
            rel <= 1e-4,
            "{:?}: LMI {} lower {lb}",
            s.blocks(),
            b.upper.bound
        );
    }
    eprintln!("worst (LMI − lower)/LMI = {worst:.2e}");
}

/// With real blocks the D–G bound is at most the optimal-D one, its (X, G) passes an
/// independent eigenvalue check, and it is not above the engine's BFGS D–G bound.
#[test]
fn dg_is_at_most_optimal_d_and_certified() {
    let mut rng = rng(205);
    let engine = MuSettings::default();
    let mut n = 0;
    let mut worst_vs_engine: (f64, String) = (f64::NEG_INFINITY, String::new());
    while n < 20 {
        let s = rand_structure(&mut rng, false);
        if !s.has_real() {
            continue;
        }
        n += 1;
        let (r, c) = s.q_shape();
        let q = rand_mat(&mut rng, r, c);
        let d = lmi_bound(
            q.as_ref(),
            &s,
            LmiBoundKind::OptimalD,
            &lmi_settings(),
            None,
        )
        .unwrap();
        let dg = lmi_bound(q.as_ref(), &s, LmiBoundKind::MixedDG, &lmi_settings(), None).unwrap();
        let what = format!("case {n} {:?}", s.blocks());
        check_certified(&q, &s, &dg, &what);
        assert!(dg.upper.g.is_some());
        assert!(
            dg.upper.bound <= d.upper.bound * (1.0 + 1e-7),
            "{what}: D–G {} > D {}",
            dg.upper.bound,
            d.upper.bound
        );
        let e = mixed::upper_mixed(q.as_ref(), &s, &engine, None).unwrap();
        let rel = (dg.upper.bound - e.bound) / e.bound.max(1e-300);
        if rel > worst_vs_engine.0 {
            worst_vs_engine = (
                rel,
                format!("{what}: lmi {} engine {}", dg.upper.bound, e.bound),
            );
        }
        assert!(
            dg.upper.bound <= e.bound * (1.0 + 1e-6) + 1e-12,
            "{what}: LMI D–G {} above the engine's {}",
            dg.upper.bound,
            e.bound
        );
    }
    eprintln!(
        "max (lmi − engine)/engine for D–G = {:.2e}: {}",
        worst_vs_engine.0, worst_vs_engine.1
    );
}

/// A warm start never makes the bound worse than the warm D itself.
#[test]
fn warm_start_is_used() {
    let mut rng = rng(206);
    let s = complex_structure(&mut rng);
    let (r, c) = s.q_shape();
    let q = rand_mat(&mut rng, r, c);
    let e = dscale::upper_complex(q.as_ref(), &s, &MuSettings::default(), None).unwrap();
    let warm = WarmStart {
        d: Some(e.d.clone()),
        ..Default::default()
    };
    let b = upper_lmi(q.as_ref(), &s, &lmi_settings(), Some(&warm)).unwrap();
    assert!(b.bound <= e.bound * (1.0 + 1e-12));
    let bad = WarmStart {
        d: Some(Scalings { blocks: vec![] }),
        ..Default::default()
    };
    assert!(matches!(
        upper_lmi(q.as_ref(), &s, &lmi_settings(), Some(&bad)),
        Err(MuError::WarmStart { .. })
    ));
}

/// The solve budget is a status with a valid bound, not an error.
#[test]
fn solve_limit_is_a_status_with_a_valid_bound() {
    let mut rng = rng(207);
    let s = BlockStructure::new(vec![Block::ComplexScalar { repeat: 1 }; 6]).unwrap();
    let q = rand_mat(&mut rng, 6, 6);
    let mut st = lmi_settings();
    st.max_solves = 1;
    st.lower_start = false;
    let b = lmi_bound(q.as_ref(), &s, LmiBoundKind::OptimalD, &st, None).unwrap();
    assert_eq!(b.upper.status, SolveStatus::IterationLimit);
    assert_eq!(b.solves, 1);
    check_valid(&q, &s, &b, "one solve");
}

// ---------------------------------------------------------------------------
// SLICOT AB13MD reference values
// ---------------------------------------------------------------------------

struct RefCase {
    name: String,
    s: BlockStructure,
    q: CMat,
    ab13md: f64,
}

/// tests/data/ab13md_reference.json, produced by tests/data/ab13md_reference.py with
/// slycot 0.7.1 (SLICOT AB13MD: D–G bound with diagonal D and G, one entry per block).
/// Its complex 1×1 blocks are our complex scalars, its complex p×p blocks our full
/// blocks, its real blocks our 1×1 real scalars, so its scaling sets are ours.
fn reference_cases() -> Vec<RefCase> {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/data/ab13md_reference.json"
    ))
    .unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert_eq!(v["slycot_version"], "0.7.1");
    v["cases"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| {
            let blocks = c["blocks"]
                .as_array()
                .unwrap()
                .iter()
                .map(|b| match b["kind"].as_str().unwrap() {
                    "real" => Block::RealScalar {
                        repeat: b["size"].as_u64().unwrap() as usize,
                    },
                    "complex" => Block::ComplexScalar {
                        repeat: b["size"].as_u64().unwrap() as usize,
                    },
                    _ => Block::FullComplex {
                        rows: b["rows"].as_u64().unwrap() as usize,
                        cols: b["cols"].as_u64().unwrap() as usize,
                    },
                })
                .collect();
            let (re, im) = (
                c["matrix"]["re"].as_array().unwrap(),
                c["matrix"]["im"].as_array().unwrap(),
            );
            let n = re.len();
            RefCase {
                name: c["name"].as_str().unwrap().to_string(),
                s: BlockStructure::new(blocks).unwrap(),
                q: CMat::from_fn(n, n, |i, j| {
                    c64::new(re[i][j].as_f64().unwrap(), im[i][j].as_f64().unwrap())
                }),
                ab13md: c["ab13md_bound"].as_f64().unwrap(),
            }
        })
        .collect()
}

/// Ours ≤ AB13MD × (1 + 1e-5) for the D–G bound on every case and for the optimal-D
/// bound where there are no real blocks (with real blocks the optimal-D bound treats them
/// as complex and may exceed a D–G bound); a value below AB13MD's is checked by
/// recomputing the bound from the returned scalings.
fn compare_with_ab13md(max_n: usize, min_n: usize) {
    let mut rows = Vec::new();
    for c in reference_cases() {
        let n = c.q.nrows();
        if n > max_n || n < min_n {
            continue;
        }
        let kinds: &[LmiBoundKind] = if c.s.has_real() {
            &[LmiBoundKind::MixedDG]
        } else {
            &[LmiBoundKind::OptimalD]
        };
        for &kind in kinds {
            let b = lmi_bound(c.q.as_ref(), &c.s, kind, &lmi_settings(), None).unwrap();
            check_certified(&c.q, &c.s, &b, &c.name);
            // AB13MD returns 0 where the D–G bound proves μ = 0
            let rel = (b.upper.bound - c.ab13md) / c.ab13md.max(1e-300);
            rows.push(format!(
                "{:28} {kind:?}: ours {:.10} ab13md {:.10} rel {rel:+.2e} ({} solves, {:?}, {:.3}s)",
                c.name, b.upper.bound, c.ab13md, b.solves, b.upper.status, b.lmi_time_s
            ));
            let ok = b.upper.bound <= c.ab13md * (1.0 + 1e-5) + 1e-12 * sigma_max(&c.q);
            assert!(ok, "{}", rows.last().unwrap());
            if b.upper.bound < c.ab13md {
                let rc = recompute(&c.q, &c.s, &b.upper);
                assert!(rc <= c.ab13md, "{}: recomputed {rc}", c.name);
            }
        }
    }
    eprintln!("{}", rows.join("\n"));
}

#[test]
fn ab13md_reference_small() {
    compare_with_ab13md(8, 0);
}

/// The 14- and 23-block cases: minutes with clarabel on two cores.
#[test]
#[ignore = "slow: 14×14 and 23×23 cases, run with --ignored"]
fn ab13md_reference_large() {
    compare_with_ab13md(usize::MAX, 9);
}

/// Timing of the 23-complex-scalar case: one margin solve at fixed β and the whole search.
/// Printed, not asserted.
#[test]
#[ignore = "timing, run with --ignored --nocapture"]
fn timing_23_complex_scalars() {
    let c = reference_cases()
        .into_iter()
        .find(|c| c.name == "complex_scalars_23_0")
        .unwrap();
    let st = lmi_settings();
    let m = margin_lmi(c.q.as_ref(), &c.s, c.ab13md, LmiBoundKind::OptimalD, &st).unwrap();
    let t0 = std::time::Instant::now();
    let sol = m.solve(&st.solver).unwrap();
    eprintln!(
        "one margin solve at β = AB13MD: {:?}, s = {:e}, {} IPM iterations, {:.3} s",
        sol.status,
        sol.s,
        sol.iterations,
        t0.elapsed().as_secs_f64()
    );
    let t0 = std::time::Instant::now();
    let b = lmi_bound(c.q.as_ref(), &c.s, LmiBoundKind::OptimalD, &st, None).unwrap();
    eprintln!(
        "whole search: bound {:.10} (AB13MD {:.10}), {} solves, {} IPM iterations, {:?}, LMI {:.3} s, total {:.3} s",
        b.upper.bound,
        c.ab13md,
        b.solves,
        b.ipm_iterations,
        b.upper.status,
        b.lmi_time_s,
        t0.elapsed().as_secs_f64()
    );
}

/// Q = 0 gives 0 without a solve; a nilpotent Q with one repeated complex scalar has
/// μ = ρ(Q) = 0, an infimum no D attains, and the bound goes to 0 geometrically.
#[test]
fn zero_and_nilpotent() {
    let s = BlockStructure::new(vec![Block::ComplexScalar { repeat: 3 }]).unwrap();
    let z = CMat::zeros(3, 3);
    let b = lmi_bound(
        z.as_ref(),
        &s,
        LmiBoundKind::OptimalD,
        &lmi_settings(),
        None,
    )
    .unwrap();
    assert_eq!((b.upper.bound, b.solves), (0.0, 0));
    let j = CMat::from_fn(3, 3, |i, k| {
        c64::new(if k == i + 1 { 1.0 } else { 0.0 }, 0.0)
    });
    let b = lmi_bound(
        j.as_ref(),
        &s,
        LmiBoundKind::OptimalD,
        &lmi_settings(),
        None,
    )
    .unwrap();
    eprintln!(
        "nilpotent: {} after {} solves, {:?}, cond X {:e}",
        b.upper.bound, b.solves, b.upper.status, b.x_condition
    );
    check_valid(&j, &s, &b, "nilpotent");
    assert!(b.upper.bound < 1e-2 && b.upper.status != SolveStatus::Converged);
}

/// The Mach 8 closed loop's Q22 at its μ peak (tests/data/mach8_q22_peak.json, 19×19, real
/// blocks 8,1,1,3,3,1,1,1): its Newton Hessians are so badly scaled that an unscaled
/// Cholesky failed, after which the method of centers pinched its level onto the current
/// value and reported `Converged` 2.4e-4 above the optimum. The fast D–G bound must match
/// the clarabel LMI here to 1e-6 and prove what it reports.
#[test]
fn dg_bound_on_the_mach8_q22_peak_matches_the_lmi() {
    let (s, qs) = mach8_q22("mach8_q22_peak.json");
    let q = &qs[0];
    let fast = mixed::upper_mixed(q.as_ref(), &s, &MuSettings::default(), None).unwrap();
    let exact = upper_mixed_lmi(q.as_ref(), &s, &lmi_settings(), None).unwrap();
    assert_fast_matches_lmi(q, &s, &fast, exact.bound, 1e-6, "fast");
}

/// The structure and matrices of a Mach 8 Q22 data file in tests/data (the `mu` command's
/// input format, real blocks only).
fn mach8_q22(file: &str) -> (BlockStructure, Vec<CMat>) {
    let path = format!("{}/tests/data/{file}", env!("CARGO_MANIFEST_DIR"));
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let s = BlockStructure::new(
        v["blocks"]
            .as_array()
            .unwrap()
            .iter()
            .map(|b| Block::RealScalar {
                repeat: b["size"].as_u64().unwrap() as usize,
            })
            .collect(),
    )
    .unwrap();
    let qs = v["matrices"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| {
            let n = m["re"].as_array().unwrap().len();
            CMat::from_fn(n, n, |i, j| {
                c64::new(
                    m["re"][i][j].as_f64().unwrap(),
                    m["im"][i][j].as_f64().unwrap(),
                )
            })
        })
        .collect();
    (s, qs)
}

/// analyze's μ(Q22) sweep at 0.75 rad/s (tests/data/mach8_q22_warm_pair.json: the grid
/// point that starts a warm-start chain and the next one), computed as the sweep does: the
/// D–G search warm-started from the neighbour claimed convergence 5.1e-7 above the clarabel
/// LMI optimum, because the last centering's Newton decrement came from conjugate
/// gradients on a Hessian factored levels before, which did not see how flat the barrier
/// had become along a valley. Convergence is now claimed only where the Hessian was
/// factored at the last level, and the bound must match the LMI to 1e-7.
#[test]
fn warm_started_dg_bound_on_the_mach8_q22_matches_the_lmi() {
    let (s, qs) = mach8_q22("mach8_q22_warm_pair.json");
    let st = MuSettings::default();
    let first = mu_bounds(qs[0].as_ref(), &s, &st, None).unwrap();
    let b = mu_bounds(qs[1].as_ref(), &s, &st, Some(&WarmStart::from(&first))).unwrap();
    assert!(b.mixed_bound);
    assert_eq!(b.status.upper_mixed, SolveStatus::Converged);
    let fast = UpperBound {
        bound: b.upper,
        d: b.d,
        g: b.g,
        iterations: 0,
        status: b.status.upper_mixed,
        center: None,
    };
    let exact = upper_mixed_lmi(qs[1].as_ref(), &s, &lmi_settings(), None).unwrap();
    assert_fast_matches_lmi(&qs[1], &s, &fast, exact.bound, 1e-7, "warm-started");
}

/// The fast D–G bound `fast` is within `tol` (relative) of the LMI optimum `lmi`, and is
/// what its scalings prove to 1e-9.
fn assert_fast_matches_lmi(
    q: &CMat,
    s: &BlockStructure,
    fast: &UpperBound,
    lmi: f64,
    tol: f64,
    what: &str,
) {
    let rel = (fast.bound - lmi) / lmi;
    assert!(
        rel.abs() <= tol,
        "{what}: {} vs LMI {lmi} (rel {rel:e}, status {:?})",
        fast.bound,
        fast.status
    );
    let proven = recompute(q, s, fast);
    assert!(
        (proven - fast.bound).abs() <= 1e-9 * fast.bound,
        "{what}: reported {} but the scalings prove {proven}",
        fast.bound
    );
}

/// The path model of the method of centers (`CentersSettings::path_factor`) changes how the
/// levels are placed, not the optimum: on repeated real structures, where the D–G optimum
/// has a multiple top eigenvalue, the bound with the model and without it match the
/// clarabel LMI to 1e-6, and each other to 1e-7.
#[test]
fn path_model_keeps_the_dg_bound_of_the_lmi() {
    let mut rng = rng(4242);
    let with = MuSettings::default();
    let mut centers = *with.upper_method.centers().unwrap();
    assert!(centers.path_factor > 0.0);
    centers.path_factor = 0.0;
    let without = MuSettings {
        upper_method: UpperMethod::Centers(centers),
        ..with
    };
    let (mut steps_with, mut steps_without) = (0, 0);
    for case in 0..4 {
        let s = BlockStructure::new(
            (0..4)
                .map(|_| Block::RealScalar {
                    repeat: rng.gen_range(1..5),
                })
                .collect(),
        )
        .unwrap();
        let (r, c) = s.q_shape();
        let q = rand_mat(&mut rng, r, c);
        let exact = upper_mixed_lmi(q.as_ref(), &s, &lmi_settings(), None).unwrap();
        let a = mixed::upper_mixed(q.as_ref(), &s, &with, None).unwrap();
        let b = mixed::upper_mixed(q.as_ref(), &s, &without, None).unwrap();
        steps_with += a.iterations;
        steps_without += b.iterations;
        let what = format!("case {case} {:?}", s.blocks());
        for (u, name) in [(&a, "with the model"), (&b, "without")] {
            assert_fast_matches_lmi(&q, &s, u, exact.bound, 1e-6, &format!("{what} {name}"));
        }
        assert!(
            (a.bound - b.bound).abs() <= 1e-7 * b.bound,
            "{what}: {} with the model, {} without",
            a.bound,
            b.bound
        );
    }
    eprintln!("Newton steps: {steps_with} with the path model, {steps_without} without");
}
