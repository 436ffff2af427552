//! hsv-synth: uncertainty modelling, structured singular value analysis and
//! fixed-structure robust synthesis for elastic high-speed vehicles.
pub mod linalg;
pub mod mu;
