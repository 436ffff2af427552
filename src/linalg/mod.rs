//! Dense linear algebra helpers built on faer.

/// Fortran-ABI BLAS/LAPACK subset for clarabel's SDP cone, served by faer.
#[cfg(not(feature = "system-lapack"))]
pub mod lapack;
