//! The optimizers of synthesis: BFGS for nonsmooth functions ([`bfgs`], the method of
//! HIFOO, with the one BFGS update of the inverse Hessian), the minimax SQP over the active
//! pieces of a max-function ([`minimax`]), the projection onto the probability simplex
//! ([`simplex`]) and the accelerated projected gradient ([`fista`]).

pub mod bfgs;
pub mod fista;
pub mod minimax;
pub mod simplex;
