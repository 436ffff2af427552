//! Stopping a long computation from outside, between its steps.
//!
//! A caller that may want to stop a run (the Python bindings, on Ctrl-C or when a progress
//! callback raises) gives the threads that do the work a [`StopFlag`]: the rayon pool's
//! workers take it in their start handler ([`StopFlag::enter`]), so that every job run on
//! that pool sees it. The computations call [`checkpoint`] between their steps — after each
//! frequency of a μ sweep, between D–K iterations, after each parameter sample — and return
//! [`Stopped`] there once the flag is set. A thread that was given no flag (the command-line
//! program) never stops: [`checkpoint`] is then one thread-local read.
//!
//! The flag is per thread, not global, so that two runs side by side on two pools stop
//! independently.

use std::cell::RefCell;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// A run was stopped from outside at a [`checkpoint`]; its partial results are dropped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("stopped from outside before it finished")]
pub struct Stopped;

/// A flag that a controlling thread sets and worker threads read at each [`checkpoint`].
#[derive(Debug, Clone, Default)]
pub struct StopFlag(Arc<AtomicBool>);

thread_local! {
    static CURRENT: RefCell<Option<StopFlag>> = const { RefCell::new(None) };
}

impl StopFlag {
    pub fn new() -> Self {
        Self::default()
    }

    /// Asks every thread that entered this flag to stop at its next checkpoint.
    pub fn stop(&self) {
        self.0.store(true, Ordering::Relaxed);
    }

    /// Clears the flag, for the next run on the same threads.
    pub fn reset(&self) {
        self.0.store(false, Ordering::Relaxed);
    }

    pub fn is_stopped(&self) -> bool {
        self.0.load(Ordering::Relaxed)
    }

    /// Makes this the flag the current thread's checkpoints read (for a rayon pool's
    /// `start_handler`, or around work on the calling thread), until [`StopFlag::leave`].
    pub fn enter(&self) {
        CURRENT.with(|c| *c.borrow_mut() = Some(self.clone()));
    }

    /// The current thread reads no flag any more.
    pub fn leave() {
        CURRENT.with(|c| *c.borrow_mut() = None);
    }
}

/// `Err(Stopped)` when the current thread's flag has been set, else `Ok`.
pub fn checkpoint() -> Result<(), Stopped> {
    CURRENT.with(|c| match &*c.borrow() {
        Some(f) if f.is_stopped() => Err(Stopped),
        _ => Ok(()),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_thread_without_a_flag_never_stops_and_one_with_a_set_flag_does() {
        assert_eq!(checkpoint(), Ok(()));
        let f = StopFlag::new();
        f.enter();
        assert_eq!(checkpoint(), Ok(()));
        f.stop();
        assert_eq!(checkpoint(), Err(Stopped));
        // another thread did not enter it
        assert_eq!(std::thread::spawn(checkpoint).join().unwrap(), Ok(()));
        f.reset();
        assert_eq!(checkpoint(), Ok(()));
        StopFlag::leave();
        f.stop();
        assert_eq!(checkpoint(), Ok(()));
    }
}
