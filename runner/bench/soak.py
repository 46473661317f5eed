"""``python -m runner.bench.soak`` (``make soak``): a long, large run with faults on every sensor, checked live.

The run: ``--trucks`` (default 500) trucks for ``--duration-s`` (default
7200 s, two simulated hours) on :func:`runner.bench.loop.bench_network`, the
built-in default estimator set, the ``premium`` sensor set (every channel of
the frame present) and, on every signal of the frame, all four fault kinds at
:data:`FAULT_RATE_PER_H` events per hour of driving each (outliers of
:data:`SIGNAL_SCALE`, bursts of a third of it for 2 s, 2 s dropouts, 3 s
stuck values).  Steps are recorded one in :data:`RECORD_EVERY` (the checks run
on every step) and checkpointed as in a normal run.

Checked on every step (:class:`SoakChecker`, the ``on_step`` hook of
:func:`runner.sim.loop.simulate`), over the trucks on the road:

* **NaN estimates**: a float output of a variant (estimate, variance, mode
  probability, offset) that is NaN on a step where the variant does not flag
  ``reset`` for that truck, once it has been finite for the truck (an estimator
  may report NaN until information supports an estimate, e.g. ``joint_ekf``);
  a truck entering a slot starts unsupported again;
* **covariances**: every covariance an estimator holds — a scalar ``P_``, a full
  (k, k, N) matrix ``P_`` (positive definite: all eigenvalues > 0), or
  the components ``<X>00_``, ``<X>01_``, ``<X>11_`` of a symmetric 2×2 matrix
  (symmetric by construction: one off-diagonal element is stored) — must be
  positive definite and finite: p > 0, or p00 > 0 and p00·p11 − p01² > 0;
* **memory**: the process's peak resident set size (``ru_maxrss``) at the end
  of the first half of the simulated time and at the end; its growth from
  the first half (hour) to the second must stay below :data:`MAX_RSS_GROWTH`.

The output ends with one line of ``key=value`` figures and ``PASS`` / ``FAIL``;
exit 0 on PASS, 1 on FAIL.
"""

from __future__ import annotations

import argparse
import dataclasses
import re
import resource
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from estimators.base import Estimator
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
    """:func:`runner.bench.memory.memory_experiment` with premium sensors, :func:`soak_faults` and no report."""
    experiment = memory_experiment(n_trucks, duration_s)
    return dataclasses.replace(
        experiment, name=f"soak{n_trucks}", sensors=PRESETS["premium"], faults=soak_faults(),
        run=dataclasses.replace(experiment.run, record_every=RECORD_EVERY, report=False))


def covariances(estimator: Estimator) -> dict[str, tuple[np.ndarray, ...]]:
    """The covariances an estimator holds: name -> (p,) for ``P_`` (scalar or (k, k, N)), (p00, p01, p11) for a 2×2."""
    found = {"P_": (estimator.P_,)} if isinstance(getattr(estimator, "P_", None), np.ndarray) else {}
    for name in vars(estimator):
        match = _COVARIANCE_TRIPLE.match(name)
        if match and all(hasattr(estimator, f"{match.group(1)}{ij}_") for ij in ("01", "11")):
            stem = match.group(1)
            found[f"{stem}_"] = tuple(getattr(estimator, f"{stem}{ij}_") for ij in ("00", "01", "11"))
    return found


def positive_definite(parts: tuple[np.ndarray, ...]) -> np.ndarray:
    """Per truck: the scalar (p,), the (k, k, N) matrix (P,) or the symmetric 2×2 (p00, p01, p11) is finite and
    positive definite."""
    if len(parts) == 1 and parts[0].ndim == 3:
        matrices = np.moveaxis(parts[0], -1, 0)
        finite = np.isfinite(matrices).all(axis=(1, 2))
        eigen = np.linalg.eigvalsh(np.where(finite[:, None, None], matrices, 1.0))
        return finite & (eigen > 0).all(axis=1)
    if len(parts) == 1:
        return np.isfinite(parts[0]) & (parts[0] > 0)
    p00, p01, p11 = parts
    with np.errstate(invalid="ignore", over="ignore"):
        return np.isfinite(p00) & np.isfinite(p01) & np.isfinite(p11) & (p00 > 0) & (p00 * p11 - p01 * p01 > 0)


@dataclasses.dataclass
class SoakChecker:
    """The ``on_step`` hook of :func:`runner.sim.loop.simulate` that checks every step (module docstring).

    Attributes
    ----------
    steps, truck_steps, covariances_checked : int
        Steps and truck-steps seen, covariance values (per truck) checked.
    nan_estimates, non_positive_definite : int
        Failures found.
    examples : list of str
        The first few failures, for the message.
    rss_marks_kib : dict of float to int
        Peak RSS (KiB) when the simulated time reached each of ``marks_s``.
    """

    step_s: float
    marks_s: tuple[float, ...]
    steps: int = 0
    truck_steps: int = 0
    covariances_checked: int = 0
    nan_estimates: int = 0
    non_positive_definite: int = 0
    examples: list = dataclasses.field(default_factory=list)
    rss_marks_kib: dict = dataclasses.field(default_factory=dict)
    _supported: dict = dataclasses.field(default_factory=dict)
    _was_active: np.ndarray | None = None

    def __call__(self, loop, estimates: dict[str, dict[str, np.ndarray]]) -> None:
        active = loop.slots.active
        entered = active & ~(self._was_active if self._was_active is not None else np.zeros_like(active))
        self._was_active = active.copy()
        self.steps += 1
        self.truck_steps += int(active.sum())
        for variant, outputs in estimates.items():
            flagged = outputs.get("reset", np.zeros_like(active))
            for output, values in outputs.items():
                if values.dtype == bool:
                    continue
                supported = self._supported.setdefault((variant, output), np.zeros_like(active))
                supported &= ~entered
                bad = active & np.isnan(values) & ~flagged & supported
                supported |= active & np.isfinite(values)
                self._count("nan_estimates", int(bad.sum()), f"{variant}.{output} NaN")
        for variant, estimator in loop.components.bank.estimators_.items():
            for name, parts in covariances(estimator).items():
                ok = positive_definite(tuple(part[..., active] for part in parts))
                self.covariances_checked += ok.size
                self._count("non_positive_definite", int(ok.size - ok.sum()), f"{variant}.{name} not SPD")
        t_s = self.steps * self.step_s
        for mark in self.marks_s:
            if mark not in self.rss_marks_kib and t_s >= mark - 1e-9:
                self.rss_marks_kib[mark] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss

    def _count(self, counter: str, n: int, what: str) -> None:
        if n:
            setattr(self, counter, getattr(self, counter) + n)
            if len(self.examples) < 5:
                self.examples.append(f"{what} on {n} truck(s) at t = {self.steps * self.step_s:.1f} s")

    def rss_growth(self) -> float:
        """Relative growth of the peak RSS from the first mark to the last."""
        first, last = (self.rss_marks_kib[m] for m in (self.marks_s[0], self.marks_s[-1]))
        return (last - first) / first


def soak(n_trucks: int, duration_s: float, run_dir: Path) -> SoakChecker:
    """Run the soak experiment into ``run_dir`` with a :class:`SoakChecker` on every step; the checker."""
    from runner.execute.run import prepare_scenario
    from runner.sim.loop import simulate
    from sumo_net.fleet import read_fleet

    experiment = soak_experiment(n_trucks, duration_s)
    scenario = prepare_scenario(experiment, run_dir)
    checker = SoakChecker(experiment.run.step_s, (duration_s / 2, duration_s))
    simulate(experiment, scenario.sumocfg_file, read_fleet(scenario.route_file), run_dir, progress=False,
             on_step=checker)
    return checker


def figures(checker: SoakChecker, n_trucks: int, duration_s: float, wall_s: float) -> tuple[str, bool]:
    """The result line (``key=value ... PASS|FAIL``) and whether every check passed."""
    marks = [checker.rss_marks_kib.get(m, 0) * 1024 / 1e6 for m in checker.marks_s]
    growth = checker.rss_growth() if all(marks) else float("nan")
    ok = (checker.nan_estimates == 0 and checker.non_positive_definite == 0 and checker.truck_steps > 0
          and growth < MAX_RSS_GROWTH)
    line = (f"trucks={n_trucks} simulated_s={duration_s:g} truck_steps={checker.truck_steps} "
            f"nan_estimates={checker.nan_estimates} covariances_checked={checker.covariances_checked} "
            f"non_spd={checker.non_positive_definite} rss_first_half_mb={marks[0]:.0f} "
            f"rss_second_half_mb={marks[-1]:.0f} rss_growth_pct={100 * growth:.1f} wall_s={wall_s:.0f} "
            f"{'PASS' if ok else 'FAIL'}")
    return line, ok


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
        checker = soak(args.trucks, args.duration_s, args.keep)
    else:
        with tempfile.TemporaryDirectory(prefix="massgrade-soak-") as tmp:
            checker = soak(args.trucks, args.duration_s, Path(tmp))
    line, ok = figures(checker, args.trucks, args.duration_s, time.perf_counter() - t0)
    for example in checker.examples:
        print(f"  {example}", file=sys.stderr)
    print(line)
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
