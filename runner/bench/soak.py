"""``python -m runner.bench.soak`` (``make soak``): a long, large run with faults on every sensor, checked live.

The run: ``--trucks`` (default 500) trucks for ``--duration-s`` (default
7200 s, two simulated hours) on :func:`runner.bench.loop.bench_network`, the
built-in default estimator set, the ``premium`` sensor set (every channel of
the frame present) and, on every signal of the frame, all four fault kinds at
:data:`FAULT_RATE_PER_H` events per hour of driving each (outliers of
:data:`SIGNAL_SCALE`, bursts of a third of it for 2 s, 2 s dropouts, 3 s
stuck values).  Steps are recorded one in :data:`RECORD_EVERY` (the checks run
on every step), in chunks of at most :data:`CHUNK_SPAN_S` of simulated time
(:func:`soak_experiment`), and checkpointed as in a normal run.

Checked on every step (:class:`SoakChecker`, the ``on_step`` hook of
:func:`runner.sim.loop.simulate`), over the trucks on the road:

* **NaN estimates**: a float output of a variant (estimate, variance, mode
  probability, offset) that is NaN on a step where the variant flags neither
  ``reset`` nor the output's ``<quantity>_withheld``
  (:data:`estimators.base.WITHHELD_OUTPUTS`: its report rule withholds it) for
  that truck, once it has been finite for the truck (an estimator may report
  NaN until it has seen its first measurements); a truck entering a slot
  starts anew;
* **covariances**: every covariance an estimator holds — a scalar ``P_``, a full
  (k, k, N) matrix ``P_`` (symmetric to :data:`SYMMETRY_TOL`, all eigenvalues > 0), or
  the components ``<X>00_``, ``<X>01_``, ``<X>11_`` of a symmetric 2×2 matrix
  (symmetric by construction: one off-diagonal element is stored) — must be
  positive definite and finite: p > 0, or p00 > 0 and p00·p11 − p01² > 0;
* **memory**: the process's peak resident set size (``ru_maxrss``) at the end
  of the first half of the simulated time and at the end; its growth from
  the first half (hour) to the second must stay below :data:`MAX_RSS_GROWTH`.

Every 600 simulated seconds a progress line gives the counts so far and the
current and peak RSS.  The output ends with one line of ``key=value`` figures
and ``PASS`` / ``FAIL``; exit 0 on PASS, 1 on FAIL.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import re
import resource
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from estimators.base import WITHHELD_OUTPUTS, Estimator
from estimators.frame import MAP_SIGNALS, SIGNALS
from runner.bench.memory import memory_experiment
from runner.experiment.schema import Experiment
from runner.truck.faults import FaultSpec
from runner.truck.sensor_config import PRESETS

#: Events per hour of driving of each fault kind on each signal.
FAULT_RATE_PER_H = 30.0
#: Outlier offset per signal, in its units (bursts: a third of it as σ).
SIGNAL_SCALE = {
    "engine_torque_Nm": 1500.0, "engine_speed_rpm": 500.0, "gear_ratio": 2.0, "wheel_speed_mps": 5.0,
    "accel_long_mps2": 3.0, "yaw_rate_radps": 0.2, "steering_angle_rad": 0.1, "lat_accel_mps2": 3.0,
    "gnss_speed_mps": 5.0, "gnss_altitude_m": 30.0,
}
#: The frame signals a truck's sensors give (the grade map's are not a sensor's).
SENSOR_SIGNALS = tuple(signal for signal in SIGNALS if signal not in MAP_SIGNALS)
#: Steps recorded: one in this many.
RECORD_EVERY = 10
#: Longest simulated time one recorded chunk covers, s.
CHUNK_SPAN_S = 900.0
#: Relative asymmetry a full covariance matrix may have (rounding), of its largest element.
SYMMETRY_TOL = 1e-9
#: Largest allowed growth of the peak RSS from the first half of the run to the second (10 %).
MAX_RSS_GROWTH = 0.10
_COVARIANCE_TRIPLE = re.compile(r"^(.*)00_$")


def soak_faults(rate_per_h: float = FAULT_RATE_PER_H) -> list[FaultSpec]:
    """Outliers, bursts, dropouts and stuck values on every sensor signal of the frame, ``rate_per_h`` each."""
    faults = []
    for signal in SENSOR_SIGNALS:
        scale = SIGNAL_SCALE[signal]
        faults += [
            FaultSpec(kind="outlier", signal=signal, rate_per_h=rate_per_h, magnitude=scale),
            FaultSpec(kind="burst", signal=signal, rate_per_h=rate_per_h, duration_s=2.0, sigma=scale / 3),
            FaultSpec(kind="dropout", signal=signal, rate_per_h=rate_per_h, duration_s=2.0),
            FaultSpec(kind="stuck", signal=signal, rate_per_h=rate_per_h, duration_s=3.0),
        ]
    return faults


def soak_experiment(n_trucks: int, duration_s: float) -> Experiment:
    """:func:`runner.bench.memory.memory_experiment` with premium sensors, :func:`soak_faults` and no report.

    A chunk holds at most :data:`CHUNK_SPAN_S` of recorded steps (fewer rows than
    ``[run] rows_per_chunk`` where the fleet is small), so that the recorder's two row
    buffers are written, and the first chunks encoded and checkpointed, within the
    first half of any soak of at least an hour.
    """
    experiment = memory_experiment(n_trucks, duration_s)
    recorded_steps = math.ceil(CHUNK_SPAN_S / (experiment.run.step_s * RECORD_EVERY))
    rows_per_chunk = min(experiment.run.rows_per_chunk, recorded_steps * n_trucks)
    return dataclasses.replace(
        experiment, name=f"soak{n_trucks}", sensors=PRESETS["premium"], faults=soak_faults(),
        run=dataclasses.replace(experiment.run, record_every=RECORD_EVERY, report=False,
                                rows_per_chunk=rows_per_chunk))


def covariances(estimator: Estimator) -> dict[str, tuple[str, ...]]:
    """The covariances an estimator holds: name -> attribute names, ``("P_",)`` for a ``P_`` of (N,), (m, N) or
    (k, k, N), ``("<X>00_", "<X>01_", "<X>11_")`` for a symmetric 2×2 stored as its three elements."""
    found = {"P_": ("P_",)} if isinstance(getattr(estimator, "P_", None), np.ndarray) else {}
    for name in vars(estimator):
        match = _COVARIANCE_TRIPLE.match(name)
        if match and all(hasattr(estimator, f"{match.group(1)}{ij}_") for ij in ("01", "11")):
            stem = match.group(1)
            found[f"{stem}_"] = tuple(f"{stem}{ij}_" for ij in ("00", "01", "11"))
    return found


def positive_definite(parts: tuple[np.ndarray, ...]) -> np.ndarray:
    """Per covariance: the scalar (p,), the (n, k, k) matrices (P,) or the symmetric 2×2 (p00, p01, p11) are finite,
    symmetric to :data:`SYMMETRY_TOL` (|P_ij − P_ji| ≤ tol·max|P|) and positive definite (p > 0; all eigenvalues
    > 0; p00 > 0 and p00·p11 − p01² > 0)."""
    with np.errstate(invalid="ignore", over="ignore"):
        if len(parts) == 1 and parts[0].ndim == 3:
            matrices = parts[0]
            finite = np.isfinite(matrices).all(axis=(1, 2))
            matrices = np.where(finite[:, None, None], matrices, 1.0)
            asymmetry = np.abs(matrices - matrices.transpose(0, 2, 1)).max(axis=(1, 2))
            symmetric = asymmetry <= SYMMETRY_TOL * np.abs(matrices).max(axis=(1, 2))
            return finite & symmetric & (np.linalg.eigvalsh(matrices) > 0).all(axis=1)
        if len(parts) == 1:
            return np.isfinite(parts[0]) & (parts[0] > 0)
        p00, p01, p11 = parts
        return np.isfinite(p00) & np.isfinite(p01) & np.isfinite(p11) & (p00 > 0) & (p00 * p11 - p01 * p01 > 0)


def resident_bytes() -> int:
    """The process's current resident set size (``/proc/self/statm``), bytes."""
    with open("/proc/self/statm") as statm:
        return int(statm.read().split()[1]) * resource.getpagesize()


def peak_resident_bytes() -> int:
    """The process's peak resident set size so far (``ru_maxrss``, KiB on Linux), bytes."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024


@dataclasses.dataclass
class _Layout:
    """Rows of the per-step stacks: the bank's float outputs, their flags and its covariances, by kind.

    ``outputs`` lists (variant, output) per row of the stacked outputs, ``flags`` (variant,
    flag) per row of the stacked flags that excuse a NaN (``reset``, ``<quantity>_withheld``)
    and ``excused_by`` the two flag rows of each output (the last row: never set);
    ``scalars`` and ``pairs`` list (variant, name, attributes, rows) per covariance whose (N,)
    or (m, N) values are stacked, ``matrices`` the (k, k, N) ones.
    """

    outputs: list
    flags: list
    excused_by: np.ndarray
    scalars: list
    pairs: list
    matrices: list

    @classmethod
    def of(cls, estimators: dict[str, Estimator], estimates: dict[str, dict[str, np.ndarray]]) -> _Layout:
        """The layout of a bank's estimators and of one step's estimates."""
        outputs = [(variant, output) for variant, values in estimates.items()
                   for output, array in values.items() if array.dtype != bool]
        withheld_by = {output: flag for flag, names in WITHHELD_OUTPUTS.items() for output in names}
        flags = [(variant, flag) for variant, values in estimates.items() for flag in values
                 if flag == "reset" or flag in WITHHELD_OUTPUTS]
        row = {flag: i for i, flag in enumerate(flags)}
        excused_by = np.array([[row.get((v, "reset"), len(flags)), row.get((v, withheld_by.get(o)), len(flags))]
                               for v, o in outputs], dtype=np.int64).reshape(-1, 2)
        scalars, pairs, matrices = [], [], []
        for variant, estimator in estimators.items():
            for name, attributes in covariances(estimator).items():
                first = getattr(estimator, attributes[0])
                entry = (variant, name, attributes, int(np.prod(first.shape[:-1])))
                (matrices if first.ndim == 3 else pairs if len(attributes) == 3 else scalars).append(entry)
        return cls(outputs, flags, excused_by, scalars, pairs, matrices)


def _stacked(estimators: dict[str, Estimator], entries: list, part: int) -> np.ndarray:
    """(rows, N): attribute ``part`` of every entry of ``entries``, each as (m, N), stacked."""
    arrays = [getattr(estimators[variant], attributes[part]) for variant, _, attributes, _ in entries]
    return np.concatenate([array.reshape(-1, array.shape[-1]) for array in arrays])


@dataclasses.dataclass
class SoakChecker:
    """The ``on_step`` hook of :func:`runner.sim.loop.simulate` that checks every step (module docstring).

    A step's float outputs are stacked into one (outputs, N) array and the
    covariances of a kind into one array each, so a check is a few NumPy
    operations per step whatever the number of variants.

    Attributes
    ----------
    steps, truck_steps, covariances_checked : int
        Steps and truck-steps seen, covariances (one per truck and matrix) checked.
    nan_estimates, non_positive_definite : int
        Failures found.
    examples : list of str
        The first few failures, for the message.
    rss_marks : dict of float to int
        Peak RSS (bytes) when the simulated time reached each of ``marks_s``.
    rss_samples : list of (float, int, int)
        Simulated time, current and peak RSS (bytes), every ``sample_every_s``.
    """

    step_s: float
    marks_s: tuple[float, ...]
    sample_every_s: float = 600.0
    log: Callable[[str], None] | None = None
    steps: int = 0
    truck_steps: int = 0
    covariances_checked: int = 0
    nan_estimates: int = 0
    non_positive_definite: int = 0
    examples: list = dataclasses.field(default_factory=list)
    rss_marks: dict = dataclasses.field(default_factory=dict)
    rss_samples: list = dataclasses.field(default_factory=list)
    _layout: _Layout | None = None
    _supported: np.ndarray | None = None
    _was_active: np.ndarray | None = None
    _started: float = dataclasses.field(default_factory=time.perf_counter)

    def __call__(self, loop, estimates: dict[str, dict[str, np.ndarray]]) -> None:
        active = loop.slots.active
        estimators = loop.components.bank.estimators_
        if self._layout is None:
            self._layout = _Layout.of(estimators, estimates)
            self._supported = np.zeros((len(self._layout.outputs), active.size), dtype=bool)
            self._was_active = np.zeros_like(active)
        entered = active & ~self._was_active
        self._was_active = active.copy()
        self.steps += 1
        self.truck_steps += int(active.sum())
        self._check_estimates(estimates, active, entered)
        self._check_covariances(estimators, active)
        self._sample_memory()

    def _check_estimates(self, estimates: dict, active: np.ndarray, entered: np.ndarray) -> None:
        """NaN where the variant flags neither ``reset`` nor the output's withheld flag, once the output was finite
        since the truck entered."""
        layout = self._layout
        values = np.stack([estimates[variant][output] for variant, output in layout.outputs])
        flags = np.stack([estimates[variant][flag] for variant, flag in layout.flags] + [np.zeros_like(active)])
        excused = flags[layout.excused_by].any(axis=1)
        supported = self._supported
        supported &= ~entered
        bad = active & np.isnan(values) & ~excused & supported
        supported |= active & np.isfinite(values)
        self._tally("nan_estimates", bad, [f"{v}.{o} NaN" for v, o in layout.outputs])

    def _check_covariances(self, estimators: dict[str, Estimator], active: np.ndarray) -> None:
        """Every covariance of the trucks on the road finite, symmetric and positive definite."""
        layout, n_active = self._layout, int(active.sum())
        for entries, parts in ((layout.scalars, 1), (layout.pairs, 3)):
            if entries:
                ok = positive_definite(tuple(_stacked(estimators, entries, i) for i in range(parts)))
                self.covariances_checked += ok.shape[0] * n_active
                names = [f"{variant}.{name} not SPD" for variant, name, _, rows in entries for _ in range(rows)]
                self._tally("non_positive_definite", active & ~ok, names)
        for variant, name, attributes, _ in layout.matrices:
            matrices = np.moveaxis(getattr(estimators[variant], attributes[0])[..., active], -1, 0)
            ok = positive_definite((matrices,))
            self.covariances_checked += ok.size
            self._tally("non_positive_definite", ~ok[None, :], [f"{variant}.{name} not SPD"])

    def _tally(self, counter: str, bad: np.ndarray, names: list[str]) -> None:
        """Count the True of ``bad`` (rows named by ``names``) and note the first failures."""
        n = int(np.count_nonzero(bad))
        if not n:
            return
        setattr(self, counter, getattr(self, counter) + n)
        for row in np.flatnonzero(bad.any(axis=1)):
            if len(self.examples) < 5:
                self.examples.append(f"{names[row]} on {int(bad[row].sum())} truck(s) at t = "
                                     f"{self.steps * self.step_s:.1f} s")

    def _sample_memory(self) -> None:
        """Peak RSS at each of ``marks_s``; current and peak RSS (and a progress line) every ``sample_every_s``."""
        t_s = self.steps * self.step_s
        for mark in self.marks_s:
            if mark not in self.rss_marks and t_s >= mark - 1e-9:
                self.rss_marks[mark] = peak_resident_bytes()
        if t_s >= (len(self.rss_samples) + 1) * self.sample_every_s - 1e-9:
            sample = (t_s, resident_bytes(), peak_resident_bytes())
            self.rss_samples.append(sample)
            if self.log is not None:
                self.log(f"t={t_s:.0f}s truck_steps={self.truck_steps} nan_estimates={self.nan_estimates} "
                         f"non_spd={self.non_positive_definite} rss_mb={sample[1] / 1e6:.0f} "
                         f"peak_rss_mb={sample[2] / 1e6:.0f} wall_s={time.perf_counter() - self._started:.0f}")

    def rss_growth(self) -> float:
        """Relative growth of the peak RSS from the first mark to the last."""
        first, last = (self.rss_marks[m] for m in (self.marks_s[0], self.marks_s[-1]))
        return (last - first) / first


def run_soak(n_trucks: int, duration_s: float, run_dir: Path, log: Callable[[str], None] | None = None) -> SoakChecker:
    """Run the soak experiment into ``run_dir`` with a :class:`SoakChecker` on every step; the checker.

    ``log`` receives the checker's progress line every 600 simulated seconds.
    """
    from runner.execute.run import prepare_scenario
    from runner.sim.loop import simulate
    from sumo_net.fleet import read_fleet

    experiment = soak_experiment(n_trucks, duration_s)
    scenario = prepare_scenario(experiment, run_dir)
    checker = SoakChecker(experiment.run.step_s, (duration_s / 2, duration_s), log=log)
    simulate(experiment, scenario.sumocfg_file, read_fleet(scenario.route_file), run_dir, progress=False,
             on_step=checker)
    return checker


def figures(checker: SoakChecker, n_trucks: int, duration_s: float, wall_s: float) -> tuple[str, bool]:
    """The result line (``key=value ... PASS|FAIL``) and whether every check passed."""
    marks = [checker.rss_marks.get(m, 0) / 1e6 for m in checker.marks_s]
    growth = checker.rss_growth() if all(marks) else float("nan")
    ok = (checker.nan_estimates == 0 and checker.non_positive_definite == 0 and checker.truck_steps > 0
          and growth < MAX_RSS_GROWTH)
    line = (f"trucks={n_trucks} simulated_s={duration_s:g} truck_steps={checker.truck_steps} "
            f"nan_estimates={checker.nan_estimates} covariances_checked={checker.covariances_checked} "
            f"non_spd={checker.non_positive_definite} rss_first_half_mb={marks[0]:.0f} "
            f"rss_second_half_mb={marks[-1]:.0f} rss_growth_pct={100 * growth:.1f} wall_s={wall_s:.0f} "
            f"{'PASS' if ok else 'FAIL'}")
    return line, ok


def progress(line: str) -> None:
    """Print a progress line of the checker, flushed (the soak's output is often a log file)."""
    print(line, flush=True)


def main(argv: list[str] | None = None) -> int:
    """Run the soak and print its figures; exit 0 on PASS, 1 on FAIL."""
    parser = argparse.ArgumentParser(prog="python -m runner.bench.soak", description=__doc__.splitlines()[0])
    parser.add_argument("--trucks", type=int, default=500)
    parser.add_argument("--duration-s", type=float, default=7200.0, help="simulated time")
    parser.add_argument("--keep", type=Path, help="write the run here and keep it (default: a temporary folder)")
    args = parser.parse_args(argv)
    print(f"== soak: {args.trucks} trucks, {args.duration_s:g} s simulated, faults on every signal ==", flush=True)
    t0 = time.perf_counter()
    if args.keep is not None:
        checker = run_soak(args.trucks, args.duration_s, args.keep, log=progress)
    else:
        with tempfile.TemporaryDirectory(prefix="massgrade-soak-") as tmp:
            checker = run_soak(args.trucks, args.duration_s, Path(tmp), log=progress)
    line, ok = figures(checker, args.trucks, args.duration_s, time.perf_counter() - t0)
    for example in checker.examples:
        print(f"  {example}", file=sys.stderr)
    print(line)
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
