"""Compiled estimator kernels: the numba twins of the numpy estimators, and the switch between the two.

The numpy implementations in :mod:`estimators.mass` and :mod:`estimators.slope`
are the readable reference; the kernels here compute the same arithmetic in
the same order, one slot at a time, compiled with numba (``cache=True``, so
each kernel is compiled once per machine and version of the kernels, and
loaded from the cache afterwards, :func:`_cache_dir`).  Every kernel steps *rows*: row r advances the state of slot
``slots[r]`` by one step of length ``dt[r]``, for every variant of the
family at once (state arrays of shape (V, F, S): variants, state rows,
slots).  A live step is N rows, one per slot; a replay or a user's log is
the whole series in one call (the time loop inside the kernel).

Switch
------
``MASSGRADE_KERNELS=numba`` (the default) runs the kernels, ``=numpy`` the
reference.  When numba cannot be imported the numpy path runs and one
``RuntimeWarning`` says so.  :func:`using` switches within a process (the
equality tests run both paths).

Modules
-------
:mod:`~estimators.kernels.families`: the estimator classes each kernel steps, their packed state and parameters
:mod:`~estimators.kernels.gaussian`: scalar twins of the slope models' acceleration law and filter algebra
:mod:`~estimators.kernels.inputs`: the arrays a kernel call reads, rows of frame signals and their features
:mod:`~estimators.kernels.joint`: the joint mass-slope-offset EKF and its calibrated twin
:mod:`~estimators.kernels.mass`: the mass kernels (FFRLS/MFFRLS and their scaled and high-passed kinds, MFFRLS with
offset and its scaled kind, RLS with multiple forgetting)
:mod:`~estimators.kernels.plan`: a bank's variants grouped by kernel family, one kernel call per family and step
:mod:`~estimators.kernels.slope`: the slope kernels (the Gaussian filters and the IMM)
:mod:`~estimators.kernels.transient`: the mass from force transients (ShiftMass)
:mod:`~estimators.kernels.warm`: every kernel compiled or loaded from the cache before it is timed

The modules' names (``KernelPlan``, ``RowInputs``, ``warm_up``, ...) are exported
lazily (:func:`estimators.exports.lazy_exports`): they import the estimator
classes, and those import :func:`step_alone` from here.
"""

from __future__ import annotations

import hashlib
import os
import warnings
from contextlib import contextmanager
from pathlib import Path
from collections.abc import Iterator

from estimators.exports import lazy_exports

#: Environment variable that selects the implementation.
ENV_VAR = "MASSGRADE_KERNELS"
#: Its values.
BACKENDS = ("numba", "numpy")

try:
    import numba as _numba
except ImportError:  # pragma: no cover - exercised only where numba is missing
    _numba = None

#: Modules (under ``estimators/``) whose constants the kernels compile in.
_CONSTANT_SOURCES = ("base.py", "vehicle_dynamics.py", "slope/monitor.py", "mass/transient.py")

_override: str | None = None
_warned = False


def _cache_dir() -> str:
    """numba's cache folder for this version of the kernels.

    numba invalidates a cached kernel only when its own file changes, not when a function or a
    constant it compiled in from another module does; so the folder is named after a hash of every
    kernel module and of the modules whose constants they compile in (``GRAVITY``, ``MAX_SLOPE_RAD``).
    It lies under ``NUMBA_CACHE_DIR`` when set, else beside these files (``~/.cache/massgrade`` when
    that is not writable).
    """
    here = Path(__file__).resolve().parent
    sources = sorted(here.glob("*.py")) + [here.parent / name for name in _CONSTANT_SOURCES]
    digest = hashlib.sha256(b"".join(path.read_bytes() for path in sources)).hexdigest()[:16]
    base = os.environ.get("NUMBA_CACHE_DIR") or (
        str(here / "__pycache__") if os.access(here, os.W_OK) else str(Path.home() / ".cache" / "massgrade"))
    return os.path.join(base, f"kernels-{digest}")


def njit(function):
    """``numba.njit(cache=True, nogil=True)`` of ``function``, cached in :func:`_cache_dir`; the plain
    function when numba is missing.

    The kernels touch no Python object, so they release the GIL (replay reads and writes chunks meanwhile).
    """
    if _numba is None:
        return function
    previous, _numba.config.CACHE_DIR = _numba.config.CACHE_DIR, _cache_dir()
    try:
        return _numba.njit(cache=True, nogil=True)(function)
    finally:
        _numba.config.CACHE_DIR = previous


def backend() -> str:
    """The implementation in force: "numba" or "numpy" (:func:`using`, else ``MASSGRADE_KERNELS``).

    Raises
    ------
    ValueError
        ``MASSGRADE_KERNELS`` holds another value.
    """
    global _warned
    chosen = _override if _override is not None else os.environ.get(ENV_VAR, "numba")
    if chosen not in BACKENDS:
        raise ValueError(f"environment variable {ENV_VAR}={chosen!r} is invalid; expected one of {BACKENDS}")
    if chosen == "numba" and _numba is None:
        if not _warned:
            warnings.warn(f"{ENV_VAR}=numba but numba cannot be imported: the estimators run their numpy "
                          "reference implementation", RuntimeWarning, stacklevel=2)
            _warned = True
        return "numpy"
    return chosen


def compiled() -> bool:
    """True when the kernels run (:func:`backend` is "numba")."""
    return backend() == "numba"


@contextmanager
def using(name: str) -> Iterator[None]:
    """Run the block with ``name`` ("numba" or "numpy") whatever the environment says."""
    global _override
    if name not in BACKENDS:
        raise ValueError(f"kernel backend {name!r} is invalid; expected one of {BACKENDS}")
    previous, _override = _override, name
    try:
        yield
    finally:
        _override = previous


def step_alone(estimator, frame, mass_kg, features):
    """The compiled step of an estimator stepped on its own, or None: run the numpy reference.

    None on the numpy path and for classes without a kernel (:mod:`estimators.kernels.plan`).
    """
    if not compiled():
        return None
    from estimators.kernels.plan import step_alone as compiled_step  # the kernels import the estimator classes

    return compiled_step(estimator, frame, mass_kg, features)


def step_bank(bank, frame, features):
    """One step of a bound bank with one kernel call per family, or None: step every variant in numpy."""
    if not compiled():
        return None
    from estimators.kernels.plan import step_bank as compiled_step

    return compiled_step(bank, frame, features)


__all__ = [
    "FAMILY_OF", "KernelPlan", "RowInputs", "backend", "compiled", "kernel_array", "step_alone",
    "step_bank", "step_rows", "using", "warm_up",
]

__getattr__, __dir__ = lazy_exports(__name__, __all__, {
    "estimators.kernels.families": ("FAMILY_OF",),
    "estimators.kernels.inputs": ("RowInputs", "kernel_array"),
    "estimators.kernels.plan": ("KernelPlan", "step_rows"),
    "estimators.kernels.warm": ("warm_up",),
})
