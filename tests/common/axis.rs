//! Helpers of the axis-certificate tests: M(jω) and Φ(ω) by the tests' own dense solves
//! (not the library's), a certificate checked by sampling each interval, its scalings
//! rebuilt from the flat JSON layout, and Mach 8 designs' loops rebuilt from report.json.

#![allow(non_snake_case)]

use faer::linalg::solvers::Solve;
use faer::Mat;
use hsv_synth::linalg::{c64, CMat, RMat};
use hsv_synth::model::{log_grid, StateSpace};
use hsv_synth::mu::axis::{AxisCertificate, AxisInterval};
use hsv_synth::mu::{BlockStructure, GScalings, Scalings};

/// M(jω) by its own dense solve (not the library's).
pub fn response(sys: &StateSpace, omega: f64) -> CMat {
    let n = sys.n_states();
    let t = Mat::from_fn(n, n, |i, j| {
        c64::new(-sys.a()[(i, j)], if i == j { omega } else { 0.0 })
    });
    let b = Mat::from_fn(n, sys.n_inputs(), |i, j| c64::new(sys.b()[(i, j)], 0.0));
    let x = t.partial_piv_lu().solve(b);
    Mat::from_fn(sys.n_outputs(), sys.n_inputs(), |i, j| {
        c64::new(sys.d()[(i, j)], 0.0) + (0..n).map(|k| x[(k, j)] * sys.c()[(i, k)]).sum::<c64>()
    })
}

/// Φ(ω) = Mᴴ X_L M + j(G M − Mᴴ Gᴴ) − β² X_R from the scalings' blocks, by the test's own
/// code (D_L = D_R here: every block is square), and its eigenvalues.
pub fn phi_eigenvalues(
    sys: &StateSpace,
    s: &BlockStructure,
    d: &Scalings,
    g: Option<&GScalings>,
    beta: f64,
    omega: Option<f64>,
) -> Vec<f64> {
    let m = match omega {
        Some(w) => response(sys, w),
        None => hsv_synth::linalg::to_complex(sys.d().as_ref()),
    };
    let k = m.ncols();
    let mut x = CMat::zeros(k, k);
    let mut gm = CMat::zeros(k, k);
    let mut real = 0;
    for (i, b) in s.blocks().iter().enumerate() {
        let r = s.q_rows(i);
        let xi = d.blocks[i].adjoint() * &d.blocks[i];
        for (a, ra) in r.clone().enumerate() {
            for (bb, rb) in r.clone().enumerate() {
                x[(ra, rb)] = if b.is_scalar() {
                    xi[(a, bb)]
                } else if a == bb {
                    xi[(0, 0)]
                } else {
                    c64::new(0.0, 0.0)
                };
                if b.is_real() {
                    if let Some(g) = g {
                        gm[(ra, rb)] = g.blocks[real][(a, bb)];
                    }
                }
            }
        }
        if b.is_real() {
            real += 1;
        }
    }
    let j = c64::new(0.0, 1.0);
    let gq = &gm * &m;
    let phi = m.adjoint() * &x * &m
        + CMat::from_fn(k, k, |a, b| j * (gq[(a, b)] - gq[(b, a)].conj()))
        - &x * faer::Scale(c64::new(beta * beta, 0.0));
    let h = CMat::from_fn(k, k, |a, b| (phi[(a, b)] + phi[(b, a)].conj()) * 0.5);
    let mut v: Vec<f64> = h.self_adjoint_eigenvalues(faer::Side::Lower).unwrap();
    v.sort_by(f64::total_cmp);
    v
}

/// Every piece of a certificate, rebuilt from its reported (D, G, β) and checked at
/// `per_piece` log-spaced samples by the test's own Φ (up to 10⁴·ω_lo on the last piece,
/// and at ω = ∞).
pub fn check_by_sampling(
    sys: &StateSpace,
    s: &BlockStructure,
    cert: &AxisCertificate,
    per_piece: usize,
) {
    let mut at = 0.0;
    for piece in &cert.intervals {
        assert_eq!(piece.omega_lo_rad_s, at, "the pieces are contiguous");
        let lo = piece.omega_lo_rad_s.max(1e-6);
        let hi = piece
            .omega_hi_rad_s
            .unwrap_or(1e4 * piece.omega_lo_rad_s.max(1.0));
        let mut ws = log_grid(lo, hi.max(lo * (1.0 + 1e-12)), per_piece);
        if piece.omega_lo_rad_s == 0.0 {
            ws.push(0.0);
        }
        for w in ws {
            let ev = phi_eigenvalues(sys, s, &piece.d, piece.g.as_ref(), piece.beta, Some(w));
            assert!(*ev.last().unwrap() < 0.0, "at ω = {w} in {piece:?}: {ev:?}");
        }
        match piece.omega_hi_rad_s {
            Some(h) => at = h,
            None => {
                let ev = phi_eigenvalues(sys, s, &piece.d, piece.g.as_ref(), piece.beta, None);
                assert!(*ev.last().unwrap() < 0.0, "at ω = ∞: {ev:?}");
                at = f64::INFINITY;
            }
        }
        assert!(piece.beta <= cert.upper);
    }
    assert_eq!(at, f64::INFINITY, "the cover reaches ∞");
}

/// Scalings from the flat layout of the JSON (`mu::scaling`): block after block, entries
/// row-major as (re, im); G over the real blocks only.
pub fn scalings_from_flat(
    s: &BlockStructure,
    d: &[f64],
    g: Option<&[f64]>,
) -> (Scalings, Option<GScalings>) {
    let blocks_of = |flat: &[f64], dims: &[usize]| -> Vec<CMat> {
        let mut at = 0;
        dims.iter()
            .map(|&r| {
                let m = CMat::from_fn(r, r, |i, j| {
                    let k = at + 2 * (i * r + j);
                    c64::new(flat[k], flat[k + 1])
                });
                at += 2 * r * r;
                m
            })
            .collect()
    };
    let all: Vec<usize> = s.blocks().iter().map(|b| b.scaling_dim()).collect();
    let real: Vec<usize> = s
        .blocks()
        .iter()
        .filter(|b| b.is_real())
        .map(|b| b.scaling_dim())
        .collect();
    (
        Scalings {
            blocks: blocks_of(d, &all),
        },
        g.map(|g| GScalings {
            blocks: blocks_of(g, &real),
        }),
    )
}

pub fn mach8() -> hsv_synth::problem::Problem {
    hsv_synth::problem::Problem::load(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/problems/mach8_flex.toml"
    )))
    .unwrap()
}

/// A design's closed loop from report.json (`controller`, physical units) on Mach 8's
/// exact LFT: Q(s) = Q22(s)·R and its block structure. The law u = C x_k + D y is scaled
/// to the LFT's signals (u_s = S_in⁻¹ u, y = S_out y_s).
pub fn mach8_design_loop(design: &serde_json::Value) -> (StateSpace, BlockStructure) {
    use hsv_synth::uncertainty::q22_realization::q22_scaled_realization;
    use hsv_synth::uncertainty::{lft_for_problem, SignalScaling};
    let pr = mach8();
    let sc = SignalScaling::scaled(&pr);
    let lft = lft_for_problem(&pr, &sc).unwrap();
    let c = &design["controller"];
    let rows = |v: &serde_json::Value| v.as_array().map_or(0, |a| a.len());
    let (nk, m, p) = (rows(&c["A"]), rows(&c["C"]), sc.output.len());
    let at = |v: &serde_json::Value, i: usize, j: usize| v[i][j].as_f64().unwrap();
    let law = StateSpace::new(
        RMat::from_fn(nk, nk, |i, j| at(&c["A"], i, j)),
        RMat::from_fn(nk, p, |i, j| at(&c["B"], i, j) * sc.output[j]),
        RMat::from_fn(m, nk, |i, j| at(&c["C"], i, j) / sc.input[i]),
        RMat::from_fn(m, p, |i, j| at(&c["D"], i, j) * sc.output[j] / sc.input[i]),
    )
    .unwrap();
    q22_scaled_realization(&lft, pr.plant.parameters(), &law).unwrap()
}

/// An axis certificate as report.json carries it (`upper`, `intervals` with flat `d`, `g`),
/// rebuilt for [`check_by_sampling`]; the counts and the lower bound are not read.
pub fn certificate_from_json(s: &BlockStructure, json: &serde_json::Value) -> AxisCertificate {
    let upper = json["upper"].as_f64().expect("upper");
    let intervals = json["intervals"]
        .as_array()
        .expect("intervals")
        .iter()
        .map(|p| {
            let num = |k: &str| p[k].as_f64();
            let flat = |k: &str| -> Option<Vec<f64>> {
                p[k].as_array()
                    .map(|v| v.iter().map(|x| x.as_f64().unwrap()).collect())
            };
            let (d, g) = scalings_from_flat(s, &flat("d").unwrap(), flat("g").as_deref());
            AxisInterval {
                omega_lo_rad_s: num("omega_lo_rad_s").unwrap(),
                omega_hi_rad_s: num("omega_hi_rad_s"),
                beta: num("beta").unwrap(),
                d,
                g,
                centre_rad_s: num("centre_rad_s"),
                proved_lo_rad_s: num("proved_lo_rad_s").unwrap(),
                proved_hi_rad_s: num("proved_hi_rad_s"),
            }
        })
        .collect();
    AxisCertificate {
        upper,
        intervals,
        fallbacks: Default::default(),
        lower: hsv_synth::mu::axis::AxisLower {
            value: 0.0,
            omega_rad_s: None,
            perturbation: None,
        },
        level_raises: Vec::new(),
        mu_solves: 0,
        interval_tests: 0,
        joint_solves: 0,
        solve_time_s: 0.0,
    }
}
