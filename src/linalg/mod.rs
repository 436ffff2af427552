//! Dense linear algebra helpers built on faer.
