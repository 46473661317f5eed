"""The flat tables of an experiment file ([run], [scoring], [estimation]) and how a TOML table becomes one."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
import math
from typing import Any

from sumo_net.fleet_spec import MAX_TRUCKS

#: Longest simulated time of a run, s (about three years).
MAX_DURATION_S = 1e8
#: Most slot-rows per chunk (each of the recorder's two buffers holds 8 B × columns × rows).
MAX_ROWS_PER_CHUNK = 10_000_000


@dataclass(frozen=True)
class RunConfig:
    """How long and how finely to simulate, and how to record.

    Attributes
    ----------
    duration_s : float
        Simulated time, s.
    step_s : float
        SUMO step and estimator sampling time, s.
    record_every : int
        Record one step in ``record_every`` (1 = all; replaying the
        estimators from a recording needs 1).
    rows_per_chunk : int
        Slot-rows per parquet chunk (memory: two buffers of ≈ 8 B × columns × rows).
    capacity : int
        Slots of the fleet axis; 0 = the number of trucks in the fleet.
    sumo_options : list of str
        Extra SUMO command-line options.
    checkpoint : bool
        Save SUMO's and the loop's state at chunk boundaries (and when stopped
        by a signal), so ``massgrade run --resume`` continues a stopped run.
    checkpoint_every_s : float
        Least wall-clock time between two checkpoints, s (0 = after every
        chunk); a checkpoint costs about 0.2 s at 1000 trucks.
    sumo_energy : bool
        Also record SUMO's own energy-model wheel power
        (``true.sumo_wheel_power_W``), an independent check of the plant's
        ``true.wheel_power_W``.
    report : bool
        Write the run's ``report.md`` / ``report.html``
        (:func:`analysis.report.report.write_report`) after its summary.
    budget : bool
        Also compute the run's error budget (``massgrade budget``) into
        ``RUN_DIR/budget/`` before the report, which then has a budget section.
    """

    duration_s: float = 1200.0
    step_s: float = 0.1
    record_every: int = 1
    rows_per_chunk: int = 250_000
    capacity: int = 0
    sumo_options: tuple[str, ...] = ()
    checkpoint: bool = True
    checkpoint_every_s: float = 30.0
    sumo_energy: bool = False
    report: bool = True
    budget: bool = False

    def __post_init__(self) -> None:
        if not 0 < self.step_s <= 1.0:
            raise ValueError(f"step_s = {self.step_s!r} must be in (0, 1] s")
        if not self.step_s <= self.duration_s <= MAX_DURATION_S:
            raise ValueError(f"duration_s = {self.duration_s!r} must be at least one step (step_s = {self.step_s!r}) "
                             f"and at most {MAX_DURATION_S:g} s")
        if self.record_every < 1:
            raise ValueError(f"record_every = {self.record_every!r} must be >= 1")
        if not 1 <= self.rows_per_chunk <= MAX_ROWS_PER_CHUNK:
            raise ValueError(f"rows_per_chunk = {self.rows_per_chunk!r} must be in [1, {MAX_ROWS_PER_CHUNK}]")
        if not 0 <= self.capacity <= MAX_TRUCKS:
            raise ValueError(f"capacity = {self.capacity!r} must be in [0, {MAX_TRUCKS}]")
        if self.checkpoint_every_s < 0:
            raise ValueError(f"checkpoint_every_s = {self.checkpoint_every_s!r} must be >= 0")

    @property
    def n_steps(self) -> int:
        """Number of simulation steps."""
        return round(self.duration_s / self.step_s)


@dataclass(frozen=True)
class ScoringConfig:
    """How recorded estimates are scored against truth.

    Attributes
    ----------
    warmup_s : float
        Seconds after each truck's departure left out of the error metrics
        (the estimators' initial transient).
    converged_tolerance : float
        Relative mass error counted as converged (0.05 = within 5 %).
    converged_window_s : float
        A truck's mass has converged if the error stays within tolerance over
        its last ``converged_window_s`` seconds on the road.
    """

    warmup_s: float = 60.0
    converged_tolerance: float = 0.05
    converged_window_s: float = 60.0

    def __post_init__(self) -> None:
        for name in ("warmup_s", "converged_window_s"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} = {getattr(self, name)!r} must be >= 0")
        if not 0 < self.converged_tolerance < 1:
            raise ValueError(f"converged_tolerance = {self.converged_tolerance!r} must be in (0, 1)")


@dataclass(frozen=True)
class EstimationConfig:
    """What the estimators are given besides the sensors.

    Attributes
    ----------
    grade_map : str
        A ``grade_map.parquet`` (``massgrade gradmap``), relative to the
        experiment file; its slope and std under each truck reach the
        estimators as the frame's ``map_grade_rad`` and ``map_grade_std_rad``
        (:mod:`runner.sim.grade_lookup`).  Empty: no map (those signals NaN).
    """

    grade_map: str = ""


def config_from_table(cls: type, table: dict, source: str, where: str):
    """Build a flat config dataclass from a TOML table; ValueError naming ``source``, ``where``, key and value."""
    known = {f.name: f for f in dataclasses.fields(cls)}
    for key in table:
        if key not in known:
            raise ValueError(
                f"{source}: {where} unknown key {key!r} (= {table[key]!r}; allowed: {', '.join(known)})"
            )
    values: dict[str, Any] = {}
    for key, value in table.items():
        default = known[key].default
        if isinstance(value, bool) or isinstance(default, bool):
            ok = isinstance(value, bool) and isinstance(default, bool)
        elif isinstance(default, float):
            ok = isinstance(value, (int, float)) and math.isfinite(value)
            value = float(value) if ok else value
        elif isinstance(default, int):
            ok = isinstance(value, int)
        elif isinstance(default, tuple):
            ok = isinstance(value, list) and all(isinstance(v, str) for v in value)
            value = tuple(value) if ok else value
        else:
            ok = isinstance(value, type(default))
        if not ok:
            expected = "a finite number" if isinstance(default, float) else type(default).__name__
            raise ValueError(f"{source}: {where} {key} = {value!r} has the wrong type (expected {expected})")
        values[key] = value
    try:
        return cls(**values)
    except ValueError as err:
        raise ValueError(f"{source}: {where} {err}") from None
