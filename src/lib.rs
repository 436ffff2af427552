//! # hsv-synth
//!
//! Uncertainty modelling, structured singular value (μ) analysis and fixed-structure
//! robust synthesis for elastic high-speed vehicles, after the paper "Uncertainty
//! Modeling for Multivariable-Control Robustness Analysis of Elastic High-Speed
//! Vehicles" (the seed).
//!
//! - [`model`]: LTI models ẋ = Ax + Bu, y = Cx + Du, frequency response
//!   G(jω) = C(jωI − A)⁻¹B + D, poles, residualization (the rigid-body model), scaling
//!   G_s = S_out⁻¹ G S_in, and the parametric plant G(δ) with exact Jacobians
//!   ∂A/∂δ_i, ∂B/∂δ_i, ∂C/∂δ_i, ∂D/∂δ_i (seed Eq. (6)).
//! - [`problem`]: the problem file (TOML) and its validation.
//! - [`linalg`]: faer-based dense helpers, and the BLAS/LAPACK subset clarabel's SDP
//!   cone needs, served by faer (no system library).
//! - [`lmi`]: linear matrix inequalities F0 + Σ x_i F_i ⪰ 0 (complex Hermitian or real)
//!   posed for and solved by clarabel.
//! - [`mu`]: block structures and bounds of the structured singular value
//!   μ(Q) ≤ inf_D σ̄(DQD⁻¹) ≤ λ̄(|Q|) (seed Eq. (2b)), lower bounds with a destabilizing Δ,
//!   frequency sweeps.
//! - [`report`]: report.json, CSV, Markdown and terminal tables, SVG plots; files
//!   written atomically.
//! - [`uncertainty`]: additive Δa* (seed Eq. (5)), Δ_rigid, Δ_cs, the structured LFT
//!   (Eqs. (6)–(8)) with P and Q22, and the seed's assumption checks.
//! - [`synthesis`]: fixed-structure controllers u = −K1(s) y + K2(s) e tuned against the
//!   structured uncertainty: tunable elements, closed loops with exact gradients, nominal
//!   stabilization, and the nonsmooth optimizer they share.
//! - [`units`]: unit conversions shared across modules (magnitudes in dB).
//! - [`interrupt`]: stopping a long run from outside between its steps.
//! - [`command`]: the commands as library calls (what the program and the Python
//!   bindings both run).
//! - [`cli`]: the `hsv-synth` command-line program.

pub mod cli;
pub mod command;
pub mod error;
pub mod interrupt;
pub mod linalg;
pub mod lmi;
pub mod model;
pub mod mu;
pub mod problem;
pub mod report;
pub mod synthesis;
pub mod uncertainty;
pub mod units;

pub use error::Error;
