"""Type stubs of hsv_synth (the functions are in the compiled module hsv_synth._native)."""

import os
from typing import Any, Callable, Dict, List, NamedTuple, Optional, Sequence, Tuple, TypedDict, Union

import numpy as np
import numpy.typing as npt

__version__: str

class InputError(ValueError):
    """Bad input; the message names where (file:line:column: field, or the argument)."""

    file: Optional[str]
    line: Optional[int]
    column: Optional[int]
    field: Optional[str]

class AnalysisError(RuntimeError):
    """A computation on valid input that failed; `report` holds a failed design's report."""

    report: Optional[Dict[str, Any]]

class Progress(NamedTuple):
    phase: str
    done: int
    total: int
    message: str

ProgressCallback = Callable[[Progress], Any]
PathLike = Union[str, "os.PathLike[str]"]

#: ("real", size) | ("complex", size) | ("full", rows, cols), or the JSON input's dicts
BlockSpec = Union[Tuple[str, int], Tuple[str, int, int], Dict[str, Union[str, int]]]

class Status(TypedDict):
    lower: str
    upper: str
    upper_complex: str
    mixed_bound: bool

class Peak(TypedDict):
    index: int
    omega_rad_s: float
    upper: float

class MuResult(TypedDict):
    """`mu` of one matrix: floats, the perturbation Δ (None when lower = 0)."""

    lower: float
    upper: float
    upper_complex: float
    upper_osborne: float
    upper_perron: float
    sigma_max: float
    perturbation: Optional[npt.NDArray[np.complex128]]
    d: npt.NDArray[np.float64]
    g: npt.NDArray[np.float64]
    solve_time_s: float
    status: Status

class MuResults(TypedDict, total=False):
    """`mu` of a stack of k matrices, and the sweeps: an array over the matrices per figure,
    the perturbations k×rows×cols (NaN where there is none), d and g k×len (a list of
    arrays if their lengths differ); the sweeps add `omega_rad_s` and `peak`."""

    lower: npt.NDArray[np.float64]
    upper: npt.NDArray[np.float64]
    upper_complex: npt.NDArray[np.float64]
    upper_osborne: npt.NDArray[np.float64]
    upper_perron: npt.NDArray[np.float64]
    sigma_max: npt.NDArray[np.float64]
    perturbation: npt.NDArray[np.complex128]
    d: Union[npt.NDArray[np.float64], List[npt.NDArray[np.float64]]]
    g: Union[npt.NDArray[np.float64], List[npt.NDArray[np.float64]]]
    solve_time_s: npt.NDArray[np.float64]
    status: List[Status]
    omega_rad_s: npt.NDArray[np.float64]
    peak: Peak

def mu(
    M: npt.ArrayLike,
    blocks: Sequence[BlockSpec],
    *,
    exact: bool = False,
    threads: Optional[int] = None,
    progress: Optional[ProgressCallback] = None,
) -> Any:
    """μ bounds of M (rows×cols: a MuResult) or of each M[k] (k×rows×cols: a MuResults)."""

def mu_sweep(
    M: npt.ArrayLike,
    omega: npt.ArrayLike,
    blocks: Sequence[BlockSpec],
    *,
    threads: Optional[int] = None,
    progress: Optional[ProgressCallback] = None,
) -> MuResults:
    """The warm-started sweep of M[k] = M(jω_k) on a strictly increasing grid, with its peak."""

def mu_frequency_response(
    sys: Any,
    omega: npt.ArrayLike,
    blocks: Sequence[BlockSpec],
    *,
    threads: Optional[int] = None,
    progress: Optional[ProgressCallback] = None,
) -> MuResults:
    """μ of sys(jω) along omega; sys a python-control StateSpace, (A, B, C, D), or alike."""

def check(path: PathLike, *, unscaled: bool = False) -> Dict[str, Any]:
    """`hsv-synth check` as data (the keys problem and plant as in report.json, and more)."""

def analyze(
    path: PathLike,
    *,
    out: Optional[PathLike] = None,
    seed: Optional[int] = None,
    threads: Optional[int] = None,
    unscaled: bool = False,
    refine: bool = False,
    progress: Optional[ProgressCallback] = None,
) -> Dict[str, Any]:
    """`hsv-synth analyze`: report.json as a dict; files written to `out` if given."""

def design(
    path: PathLike,
    *,
    structures: Optional[Union[str, Sequence[str]]] = None,
    out: Optional[PathLike] = None,
    seed: Optional[int] = None,
    threads: Optional[int] = None,
    unscaled: bool = False,
    progress: Optional[ProgressCallback] = None,
) -> Dict[str, Any]:
    """`hsv-synth design`: report.json (with `design`) as a dict; files written to `out` if given."""
