//! A μ certificate over the whole frequency axis: fixed D–G scalings held over frequency
//! intervals, each interval carved by a Hamiltonian test, the intervals covering [0, ∞].
//!
//! **Definition.** For M(s) = C(sI − A)⁻¹B + D_M (A Hurwitz) seen by the structure Δ, a
//! level β > 0, D in the commutant of Δ and G Hermitian on its real blocks (zero
//! elsewhere), let X = DᴴD (X_L on M's rows, X_R on its columns) and
//!
//! Φ(ω) = M(jω)ᴴ X_L M(jω) + j(G M(jω) − M(jω)ᴴ Gᴴ) − β² X_R = [M; I]ᴴ Π [M; I],
//! Π = [ X_L  −jGᴴ ;  jG  −β² X_R ].
//!
//! Φ(ω) ≺ 0 proves μ_Δ(M(jω)) < β (the D–G bound of [`crate::mu::mixed`]). An **axis
//! certificate** is a list of intervals I_k covering [0, ∞] (ω = ∞ included), each with
//! (D_k, G_k, β_k) such that Φ_k(ω) ≺ 0 on all of I_k; then
//! sup_ω μ(M(jω)) ≤ max_k β_k = `upper`, with no frequency left unchecked.
//!
//! **The Hamiltonian.** Write M = C X + D_M with X = (jωI − A)⁻¹B, so that
//! [M; I] = [C D_M; 0 I][X; I] and
//!
//! Φ = Xᴴ Q̂ X + Xᴴ Ŝ + Ŝᴴ X + R,
//! Q̂ = Cᴴ Π₁₁ C,  Ŝ = Cᴴ(Π₁₁ D_M + Π₁₂),  R = [D_M; I]ᴴ Π [D_M; I] = Φ(∞).
//!
//! With s = jω and Xᴴ = Bᴴ(−sI − Aᴴ)⁻¹ this is the rational matrix
//! Φ(s) = R + C_Φ (sI − A_Φ)⁻¹ B_Φ with
//!
//! A_Φ = [ A  0 ; −Q̂  −Aᴴ ],  B_Φ = [ B ; −Ŝ ],  C_Φ = [ Ŝᴴ  Bᴴ ]
//!
//! (states ξ = (sI − A)⁻¹B u and η = (−sI − Aᴴ)⁻¹(Q̂ξ + Ŝu), output Bᴴη + Ŝᴴξ + Ru).
//! When R is nonsingular the Schur complement gives
//! det Φ(s) = det R · det(sI − H) / det(sI − A_Φ) with
//!
//! H = A_Φ − B_Φ R⁻¹ C_Φ = [ A − BR⁻¹Ŝᴴ   −BR⁻¹Bᴴ ;  −Q̂ + ŜR⁻¹Ŝᴴ   −Aᴴ + ŜR⁻¹Bᴴ ].
//!
//! A_Φ has the eigenvalues of A and −Āᴴ, none on the imaginary axis, so det Φ(jω) = 0
//! exactly where jω is an eigenvalue of H. H is Hamiltonian, (JH)ᴴ = JH with
//! J = [0 I; −I 0], so its eigenvalues come in pairs λ, −λ̄; Π is complex (the j in front
//! of G), so H is a complex Hamiltonian, and a dense complex eigensolver is used on the
//! 2n_x × 2n_x matrix: O(n_x³) per test, about 25·(2n_x)³ flops with both eigenvector sets
//! (faer has no structure-preserving Hamiltonian solver). R ≺ 0 is the condition at
//! ω = ∞. The tests form H for the congruent, β-normalised loop N/β with
//! N = D_L M D_R⁻¹, where Π = [I −jĜᴴ; jĜ −I], Ĝ = D_R⁻ᴴ G D_L⁻¹/β
//! ([`hamiltonian`]): same crossings, better conditioned.
//!
//! With G = 0, D = I and one full complex block, Φ ≺ 0 ⇔ σ̄(M(jω)) < β and H is the
//! Boyd–Balakrishnan / Bruinsma–Steinbuch Hamiltonian of the H∞ norm ([`hinf`]).
//!
//! **Files.** [`scalings`]: (D, G) as dense D_L, D_R⁻¹, G̃. [`system`]: M(s), its scaled
//! realization and the check at one frequency. [`hamiltonian`]: H and its axis eigenvalues.
//! [`interval`]: the interval around a centre. [`rounding`]: the floating-point error
//! bounds every test carries. [`joint`]: scalings that hold a level at several
//! frequencies at once. [`cover`]: the intervals that cover [0, ∞]. [`certificate`]: what
//! a cover reports. [`hinf`]: the H∞ special case.

pub mod certificate;
pub mod cover;
mod error;
pub mod hamiltonian;
pub mod hinf;
pub mod interval;
pub mod joint;
pub mod rounding;
pub mod scalings;
pub mod system;

pub use certificate::{
    AxisCertificate, AxisInterval, AxisLower, Fallback, FallbackKind, Fallbacks,
};
pub use cover::{axis_certificate, AxisSettings};
pub use error::AxisError;
pub use hamiltonian::{crossings, Crossing, CrossingSet};
pub use hinf::{hinf_norm, HinfNorm};
pub use interval::{interval_around, Centre, Interval, IntervalTest, Verdict};
pub use scalings::FixedScalings;
pub use system::{AxisSystem, PointCheck, ScaledLoop};
