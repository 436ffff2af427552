//! Conversions between units that more than one module needs: magnitudes in dB,
//! 20 log₁₀(x). It sits below every module that uses it (the uncertainty models compare
//! bounds in dB, the reports write them), so none of them imports the other for it.

/// The floor of [`to_db`], in dB: what a magnitude of exactly 0 (or below 10⁻²⁰) maps to.
///
/// −400 dB is far below anything a double-precision frequency response resolves
/// (σ̄ ≈ 10⁻¹⁶ relative is −320 dB), so it never hides a real value, and it is finite, so
/// it passes the output contract and plots as the bottom of the page rather than a gap.
pub const DB_FLOOR: f64 = -400.0;

/// 20 log₁₀(x) in dB for a magnitude x ≥ 0, floored at [`DB_FLOOR`] (so `to_db(0.0)` is
/// −400 dB, never −∞ or NaN). `to_db(f64::INFINITY)` is +∞.
///
/// A negative or NaN `x` is not a magnitude; it gives NaN so the mistake is not hidden,
/// and the reports' CSV writer then refuses it with the column and row named.
pub fn to_db(x: f64) -> f64 {
    if x.is_nan() || x < 0.0 {
        f64::NAN
    } else {
        (20.0 * x.log10()).max(DB_FLOOR)
    }
}
