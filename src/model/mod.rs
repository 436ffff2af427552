//! The parametric plant: how matrix entries depend on the uncertain parameters.
pub mod expr;
