//! What a controller is closed around: the design model ([`design_model`], the LFT built
//! once and passed in; [`disk_channel`] adds a loop's disk to its LFT), the generalized plant and its closed loop N = F_l(P, K)
//! ([`generalized`]), Q = N·R and its μ sweep ([`q`]), the nominal closed-loop matrix
//! A_cl with its poles ([`poles`]) and the step responses read from the same A_cl
//! ([`step`]).

pub mod design_model;
pub mod disk_channel;
pub mod generalized;
pub mod poles;
pub mod q;
pub mod step;
