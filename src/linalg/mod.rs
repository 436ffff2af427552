//! Dense linear algebra helpers built on faer.

#[cfg(not(feature = "system-lapack"))]
pub mod lapack;
