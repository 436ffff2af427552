//! The tunable controller u = −K1(s) y + K2(s) e: element kinds ([`elements`]), a
//! `[design]` structure as one parameter vector θ with its bounds and realizations
//! ([`structure`]), and the box map of the tuning coordinates ([`box_map`]).

pub mod box_map;
pub mod elements;
pub mod structure;
