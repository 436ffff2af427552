"""hsv-synth from Python: μ analysis and fixed-structure robust synthesis for elastic
high-speed vehicles.

Each function is a command of the ``hsv-synth`` program and gives what it writes, bit for
bit: :func:`mu` and :func:`mu_sweep` are ``hsv-synth mu`` (without and with
``omega_rad_s``), :func:`mu_frequency_response` the sweep of a state-space model's
frequency response, :func:`check`, :func:`analyze` and :func:`design` return the report
as a dict with the keys of report.json, and write files only when ``out`` is given.

Bad input raises :class:`InputError` (a ``ValueError``) naming where; a computation that
failed raises :class:`AnalysisError` (a ``RuntimeError``). The work runs with the GIL
released; Ctrl-C stops it between frequencies, samples or D–K iterations. ``progress=``
takes a callable that is given a :class:`Progress` as the work advances (no progress bars
are drawn).
"""

from typing import Any, NamedTuple, Optional

from ._native import (
    AnalysisError,
    InputError,
    __version__,
    _mu_state_space,
    analyze,
    check,
    design,
    mu,
    mu_sweep,
)

__all__ = [
    "AnalysisError",
    "InputError",
    "Progress",
    "analyze",
    "check",
    "design",
    "mu",
    "mu_frequency_response",
    "mu_sweep",
    "__version__",
]


# class-level defaults, so that an InputError raised without them has them too
for _name in ("file", "line", "column", "field"):
    setattr(InputError, _name, None)
AnalysisError.report = None


def _input_error(field: str, text: str) -> InputError:
    e = InputError(f"{field}: {text}")
    e.field = field
    return e


class Progress(NamedTuple):
    """What a ``progress=`` callback is given: the phase ("sampling", "designs",
    "μ bounds"), the steps done and in all, and what the phase is doing now (a design's
    stage, its D–K peak)."""

    phase: str
    done: int
    total: int
    message: str


def _state_space(sys: Any):
    """(A, B, C, D) of a python-control StateSpace (or TransferFunction, converted with
    control.ss), of anything with attributes A, B, C, D, or of an (A, B, C, D) tuple."""
    if all(hasattr(sys, k) for k in ("A", "B", "C", "D")):
        dt = getattr(sys, "dt", 0)
        if dt not in (0, None) and dt is not False:
            raise _input_error(
                "sys",
                f"a discrete-time model (dt = {dt!r}); mu_frequency_response takes "
                "a continuous-time model, evaluated at s = jω",
            )
        return sys.A, sys.B, sys.C, sys.D
    if isinstance(sys, (tuple, list)) and len(sys) == 4:
        return tuple(sys)
    if type(sys).__module__.split(".")[0] == "control":
        import control  # only when the caller passes one of its models

        return _state_space(control.ss(sys))
    raise _input_error(
        "sys",
        f"{type(sys).__name__} is not a state-space model; give a python-control "
        "StateSpace, an (A, B, C, D) tuple of arrays, or an object with attributes A, B, C, D",
    )


def mu_frequency_response(
    sys: Any,
    omega: Any,
    blocks: Any,
    *,
    threads: Optional[int] = None,
    progress: Any = None,
) -> dict:
    """μ bounds of G(jω) = C(jωI − A)⁻¹B + D along the strictly increasing grid ``omega``
    (rad/s): the warm-started sweep of :func:`mu_sweep` on the model's frequency
    response, with its peak. ``sys`` is a python-control StateSpace (python-control is
    imported only when one of its models is passed), an (A, B, C, D) tuple of arrays, or
    anything with those attributes; its outputs × inputs must fit ``blocks``."""
    a, b, c, d = _state_space(sys)
    return _mu_state_space(a, b, c, d, omega, blocks, threads=threads, progress=progress)
