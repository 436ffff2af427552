//! What a design must meet, one requirement per file: robust stability (μ of the
//! uncertainty channels) and robust performance ([`robust_performance`], μ with the
//! performance channels and their full block Δ_p).

pub mod robust_performance;
