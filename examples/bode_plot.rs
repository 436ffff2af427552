//! Writes a sample σ̄ plot: |G(jω)| of ω_n²/(s² + 2ζω_n s + ω_n²), ω_n = 18 rad/s, for
//! three dampings, with mode and pole markers. `cargo run --release --example bode_plot
//! -- /tmp/plot.svg`, then view it (e.g. `rsvg-convert /tmp/plot.svg -o /tmp/plot.png`).

use hsv_synth::report::{to_db, LinePlot, Marker, Series};

fn main() {
    let path = std::env::args().nth(1).unwrap_or_else(|| "plot.svg".into());
    let wn = 18.0_f64;
    let omega: Vec<f64> = (0..=500)
        .map(|k| 10f64.powf(-2.0 + 5.0 * k as f64 / 500.0))
        .collect();
    let mut plot = LinePlot::new(
        "Singular values of G(jω)",
        "Frequency ω (rad/s)",
        "σ̄(G(jω)) (dB)",
    );
    plot.x_log = true;
    for zeta in [0.02, 0.1, 0.7] {
        let mag: Vec<f64> = omega
            .iter()
            .map(|&w| {
                let re = wn * wn - w * w;
                let im = 2.0 * zeta * wn * w;
                to_db(wn * wn / re.hypot(im))
            })
            .collect();
        plot.series
            .push(Series::new(format!("ζ = {zeta}"), omega.clone(), mag));
    }
    plot.vertical_markers
        .push(Marker::new(17.6, "elastic mode 17.6 rad/s"));
    plot.vertical_markers
        .push(Marker::new(1.46, "unstable pole 1.46 rad/s"));
    std::fs::write(&path, plot.to_svg()).expect("write the SVG");
    println!("wrote {path}");
}
