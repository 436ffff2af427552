//! Running the library's work from Python: with the GIL released, on a rayon pool whose
//! workers read a [`StopFlag`], while the calling thread waits, forwards progress to the
//! `progress=` callback and checks for Ctrl-C. On a signal (or a callback that raises) the
//! flag is set, the work stops at its next checkpoint (between frequencies, samples or
//! D–K iterations), and the Python exception is raised once the work has let go.

use crate::errors::to_py;
use hsv_synth::command::Observer;
use hsv_synth::interrupt::StopFlag;
use hsv_synth::Error;
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::PyTuple;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::mpsc::{channel, RecvTimeoutError, Sender};
use std::sync::Mutex;
use std::time::Duration;

/// How often the waiting thread looks for Ctrl-C when nothing else happens.
const SIGNAL_POLL: Duration = Duration::from_millis(20);

/// Idle pools kept for the next call (one per concurrent call is created as needed).
const IDLE_POOLS: usize = 4;

/// A rayon pool whose workers read `flag` at their checkpoints; used by one call at a time.
struct Pool {
    threads: usize,
    pool: rayon::ThreadPool,
    flag: StopFlag,
}

static IDLE: Mutex<Vec<Pool>> = Mutex::new(Vec::new());

/// RAYON_NUM_THREADS, else the cores available; read once (finding the cores reads cgroup
/// files, tens of microseconds).
fn default_threads() -> usize {
    static N: std::sync::OnceLock<usize> = std::sync::OnceLock::new();
    *N.get_or_init(|| {
        std::env::var("RAYON_NUM_THREADS")
            .ok()
            .and_then(|s| s.parse().ok())
            .filter(|&n: &usize| n > 0)
            .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
    })
}

fn checkout(threads: usize) -> Result<Pool, Error> {
    let idle = {
        let mut idle = IDLE.lock().unwrap_or_else(|e| e.into_inner());
        idle.iter()
            .position(|p| p.threads == threads)
            .map(|i| idle.swap_remove(i))
    };
    if let Some(p) = idle {
        p.flag.reset();
        return Ok(p);
    }
    let flag = StopFlag::new();
    let f = flag.clone();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .thread_name(|i| format!("hsv-synth-{i}"))
        .start_handler(move |_| f.enter())
        .build()
        .map_err(|e| Error::Analysis(format!("cannot start {threads} worker threads: {e}")))?;
    Ok(Pool {
        threads,
        pool,
        flag,
    })
}

fn checkin(p: Pool) {
    let mut idle = IDLE.lock().unwrap_or_else(|e| e.into_inner());
    if idle.len() < IDLE_POOLS {
        idle.push(p);
    }
}

/// The worker count asked (`threads=`), validated.
pub fn threads(threads: Option<i64>) -> PyResult<usize> {
    match threads {
        None => Ok(default_threads()),
        Some(n) if (1..=4096).contains(&n) => Ok(n as usize),
        Some(n) => Err(crate::errors::input_error(
            "threads",
            &format!("{n} worker threads: give at least 1 (or None for all cores)"),
        )),
    }
}

enum Event<T> {
    Start(String, u64),
    Advance(u64),
    Message(String),
    Finish,
    Warning(String),
    Done(Result<T, Error>),
    Panicked(String),
}

/// The observer the work is given: every event goes to the waiting thread.
struct Forward<T> {
    tx: Sender<Event<T>>,
}

impl<T: Send> Observer for Forward<T> {
    fn start(&self, what: &str, len: u64) {
        let _ = self.tx.send(Event::Start(what.to_string(), len));
    }
    fn advance(&self, n: u64) {
        let _ = self.tx.send(Event::Advance(n));
    }
    fn message(&self, text: &str) {
        let _ = self.tx.send(Event::Message(text.to_string()));
    }
    fn finish(&self) {
        let _ = self.tx.send(Event::Finish);
    }
    fn warning(&self, text: &str) {
        let _ = self.tx.send(Event::Warning(text.to_string()));
    }
}

/// What the `progress=` callback is told: the phase, steps done and in all, and the
/// phase's current message.
#[derive(Default)]
struct State {
    phase: String,
    done: u64,
    total: u64,
    message: String,
}

static PROGRESS_TYPE: PyOnceLock<Py<PyAny>> = PyOnceLock::new();

fn report(py: Python<'_>, callback: &Py<PyAny>, s: &State) -> PyResult<()> {
    let ty = PROGRESS_TYPE.get_or_try_init(py, || -> PyResult<Py<PyAny>> {
        Ok(py.import("hsv_synth")?.getattr("Progress")?.unbind())
    })?;
    let info = ty
        .bind(py)
        .call1((s.phase.as_str(), s.done, s.total, s.message.as_str()))?;
    callback.bind(py).call1(PyTuple::new(py, [info])?)?;
    Ok(())
}

fn warn(py: Python<'_>, text: &str) -> PyResult<()> {
    let warnings = py.import("warnings")?;
    let category = py.get_type::<pyo3::exceptions::PyUserWarning>();
    warnings.call_method1("warn", (text, category, 2))?;
    Ok(())
}

/// Runs `work` on a pool of `threads` workers with the GIL released, as the module doc says.
pub fn run<T, F>(
    py: Python<'_>,
    threads: usize,
    progress: Option<Py<PyAny>>,
    work: F,
) -> PyResult<T>
where
    T: Send,
    F: FnOnce(&dyn Observer) -> Result<T, Error> + Send,
{
    let pool = checkout(threads).map_err(|e| to_py(py, &e))?;
    let (tx, rx) = channel::<Event<T>>();
    let on = &pool;
    let outcome: (Option<Result<T, Error>>, Option<PyErr>) = py.detach(move || {
        let pool = on;
        pool.pool.in_place_scope(|s| {
            let obs = Forward { tx: tx.clone() };
            let done = tx;
            s.spawn(move |_| {
                let r = catch_unwind(AssertUnwindSafe(|| work(&obs)));
                let _ = done.send(match r {
                    Ok(r) => Event::Done(r),
                    Err(p) => Event::Panicked(panic_text(&p)),
                });
            });
            let mut state = State::default();
            let mut pending: Option<PyErr> = None;
            let result = loop {
                let ev = rx.recv_timeout(SIGNAL_POLL);
                let mut show = false;
                match ev {
                    Ok(Event::Done(r)) => break Some(r),
                    Ok(Event::Panicked(text)) => {
                        break Some(Err(Error::Analysis(format!(
                            "internal error (a bug of hsv-synth, please report it): {text}"
                        ))))
                    }
                    Ok(Event::Start(what, len)) => {
                        state = State {
                            phase: what,
                            total: len,
                            ..State::default()
                        };
                        show = true;
                    }
                    Ok(Event::Advance(n)) => {
                        state.done += n;
                        show = true;
                    }
                    Ok(Event::Message(m)) => {
                        state.message = m;
                        show = true;
                    }
                    Ok(Event::Finish) => {}
                    Ok(Event::Warning(w)) => {
                        if pending.is_none() {
                            if let Err(e) = Python::attach(|py| warn(py, &w)) {
                                pending = Some(e);
                            }
                        }
                    }
                    Err(RecvTimeoutError::Timeout) => {}
                    Err(RecvTimeoutError::Disconnected) => break None,
                }
                if pending.is_none() {
                    let r = Python::attach(|py| -> PyResult<()> {
                        py.check_signals()?;
                        match (&progress, show) {
                            (Some(cb), true) => report(py, cb, &state),
                            _ => Ok(()),
                        }
                    });
                    if let Err(e) = r {
                        pending = Some(e);
                    }
                }
                if pending.is_some() && !pool.flag.is_stopped() {
                    pool.flag.stop();
                }
            };
            (result, pending)
        })
    });
    checkin(pool);
    match outcome {
        (_, Some(e)) => Err(e),
        (Some(Ok(v)), None) => Ok(v),
        (Some(Err(e)), None) => Err(to_py(py, &e)),
        (None, None) => Err(to_py(
            py,
            &Error::Analysis("internal error: the worker ended without a result".into()),
        )),
    }
}

/// Runs short `work` on the calling thread with the GIL released (no progress, no stop:
/// for one matrix, where there is no step to stop between).
pub fn inline<T, F>(py: Python<'_>, work: F) -> PyResult<T>
where
    T: Send,
    F: FnOnce() -> Result<T, Error> + Send,
{
    let r = py.detach(|| catch_unwind(AssertUnwindSafe(work)));
    match r {
        Ok(Ok(v)) => Ok(v),
        Ok(Err(e)) => Err(to_py(py, &e)),
        Err(p) => Err(to_py(
            py,
            &Error::Analysis(format!(
                "internal error (a bug of hsv-synth, please report it): {}",
                panic_text(&p)
            )),
        )),
    }
}

fn panic_text(p: &Box<dyn std::any::Any + Send>) -> String {
    p.downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| p.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "a panic without a message".into())
}
