//! The axis certificate drawn over μ curves: each interval [ω_lo, ω_hi] of the cover
//! ([`crate::mu::axis`]) as a horizontal step at its level β, so that the plot shows the
//! bound that holds between the grid's points, sup_ω μ ≤ max β, next to the points the
//! grid computed.

use crate::mu::axis::AxisCertificate;
use crate::report::{Colour, Dash, LineStyle, Series};

/// The cover's levels as one stepped series clipped to the plot's frequency range
/// [lo, hi] (rad/s, lo > 0 for a log axis): (ω_lo, β), (ω_hi, β) for each interval that
/// meets the range, in increasing ω; named "`name`: axis certificate …" and drawn in
/// `style`.
pub fn cover_series(
    name: &str,
    cert: &AxisCertificate,
    (lo, hi): (f64, f64),
    style: LineStyle,
) -> Series {
    let (mut x, mut y) = (Vec::new(), Vec::new());
    for i in &cert.intervals {
        let a = i.omega_lo_rad_s.max(lo);
        let b = i.omega_hi_rad_s.unwrap_or(f64::INFINITY).min(hi);
        if a < b {
            x.extend([a, b]);
            y.extend([i.beta, i.beta]);
        }
    }
    Series::new(
        format!(
            "{name}axis certificate, β of its {} intervals (sup μ ≤ {:.4})",
            cert.intervals.len(),
            cert.upper
        ),
        x,
        y,
    )
    .with_style(style)
}

/// The style of a cover drawn alone: black, solid, thin.
pub const COVER_STYLE: LineStyle = LineStyle {
    colour: Colour::rgb(0x00, 0x00, 0x00),
    dash: Dash::Solid,
    width_px: 1.2,
};
