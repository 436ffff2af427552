//! The optimizers of synthesis: BFGS for nonsmooth functions ([`bfgs`], the method of
//! HIFOO) and the minimax SQP over the active pieces of a max-function ([`minimax`]).

pub mod bfgs;
pub mod minimax;
