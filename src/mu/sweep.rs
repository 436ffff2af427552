//! Frequency sweep (placeholder).
use super::MuBounds;
pub struct SweepResult {
    pub omega_rad_s: Vec<f64>,
    pub bounds: Vec<MuBounds>,
    pub peak: PeakInfo,
}
pub struct PeakInfo;
pub fn sweep() {}
pub fn refine_peak() {}
