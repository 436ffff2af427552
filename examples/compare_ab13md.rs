//! Dev-only: times our optimal-D (complex blocks) and D–G (real blocks) bounds on the
//! matrices benches/ab13md_timing.py timed SLICOT AB13MD on, and prints the ratio of the
//! medians. Run through benches/compare_ab13md.sh.

use faer::Mat;
use hsv_synth::linalg::c64;
use hsv_synth::mu::{dscale, mixed, Block, BlockStructure, MuSettings};
use std::time::Instant;

fn main() {
    let path = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "target/ab13md_timing.json".into());
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    let settings = MuSettings::default();
    println!(
        "{:<22} {:>12} {:>12} {:>9} {:>12} {:>12} {:>10}",
        "case", "AB13MD ms", "ours ms", "speed-up", "AB13MD μ̄", "ours μ̄", "ours/AB13MD"
    );
    let cases = v["cases"].as_object().unwrap();
    for (name, c) in cases {
        let k = c["blocks"].as_u64().unwrap() as usize;
        let re = &c["matrix"]["re"];
        let im = &c["matrix"]["im"];
        let q = Mat::from_fn(k, k, |i, j| {
            c64::new(re[i][j].as_f64().unwrap(), im[i][j].as_f64().unwrap())
        });
        let real = c["kind"] == "real";
        let s = BlockStructure::new(vec![
            if real {
                Block::RealScalar { repeat: 1 }
            } else {
                Block::ComplexScalar { repeat: 1 }
            };
            k
        ])
        .unwrap();
        let mut times = Vec::new();
        let mut bound = f64::NAN;
        let start = Instant::now();
        while times.len() < 3 || (start.elapsed().as_secs_f64() < 3.0 && times.len() < 200) {
            let t0 = Instant::now();
            let b = if real {
                mixed::upper_mixed(q.as_ref(), &s, &settings, None)
                    .unwrap()
                    .bound
            } else {
                dscale::upper_complex(q.as_ref(), &s, &settings, None)
                    .unwrap()
                    .bound
            };
            times.push(t0.elapsed().as_secs_f64());
            bound = b;
        }
        times.sort_by(f64::total_cmp);
        let ours = times[times.len() / 2];
        let (Some(theirs), Some(ab)) = (c["median_s"].as_f64(), c["ab13md_bound"].as_f64()) else {
            println!(
                "{:<22} {:>12} {:>12.3} {:>9} {:>12} {:>12.6}   AB13MD failed: {}",
                name,
                "—",
                ours * 1e3,
                "—",
                "—",
                bound,
                c["ab13md_error"].as_str().unwrap_or("no time recorded")
            );
            continue;
        };
        println!(
            "{:<22} {:>12.3} {:>12.3} {:>8.1}× {:>12.6} {:>12.6} {:>10.6}",
            name,
            theirs * 1e3,
            ours * 1e3,
            theirs / ours,
            ab,
            bound,
            bound / ab
        );
    }
}
