"""``massgrade estimate``: one real vehicle's log through the estimators, written and scored.

The log is read and checked by :mod:`runner.logs.vehicle_log` (its columns,
units and checks are documented there and in the README "Log format").
How its rows become frames (:class:`estimators.frame.Frame`):

* **Time.** Each row is one frame with its own sampling time Δt_k (the
  log's intervals, :attr:`runner.logs.vehicle_log.VehicleLog.sample_intervals_s`);
  before every row that follows a gap one empty frame is stepped, in which
  every estimator holds its state.
* **Traction force.** ``traction_force_n`` enters as engine torque F with
  gear ratio 1 and final drive, driveline efficiency and wheel radius 1 for
  this run, so the estimators' F_t = T·i_g·i_0·η / r_e is exactly F (the
  vehicle file's ``final_drive``, ``driveline_efficiency`` and
  ``wheel_radius_m`` are then unused: nothing else reads them).  Without
  the gear the rotating inertia reflected to the wheels is unknown: the
  inertias are NaN for this run (the joint EKF then takes m_rot = 0).
* **Support.** An estimate whose quantity the log's signals do not support
  (the kind's ``requires``: e.g. no accelerometer for the regressions on
  a_sen and the slope filters) is NaN (the bank's ``signals``: the signals
  with a finite value in the log; :func:`support_lines` says which).

Scores (when a reference exists): per estimator and quantity over the samples
at least ``warmup_s`` after the first, the metrics ``estimate`` of
:mod:`analysis.metrics.registry` (``rmse``, ``bias``) of e_k = x̂_k − x_k
(mass kg, slope deg), NaN estimates left out.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa

from analysis.rundir import estimate_column, parse_column
from estimators.bank import VariantSpec, default_variants
from estimators.base import supported_quantities
from estimators.frame import FLAGS, SIGNALS
from estimators.registry import create, estimator_class
from sumo_net.files import write_parquet
from sumo_net.files import write_csv_atomic
from runner.logs.frames import FrameStepper, LogError
from runner.logs.vehicle_file import VehicleFile, read_vehicle_file
from runner.logs.vehicle_log import VehicleLog, read_vehicle_log
from analysis.metrics.registry import ERROR_UNITS, metrics_of, sample_value

#: Outputs written to estimates.parquet: estimator output -> (column suffix, scale, reference, unit).
ESTIMATE_OUTPUTS = {"mass_kg": ("mass_kg", 1.0, "mass", ERROR_UNITS["absolute"]["mass"]),
                    "slope_rad": ("slope_deg", float(np.degrees(1.0)), "slope", ERROR_UNITS["absolute"]["slope"])}


def vehicle_variants(variants: list[VariantSpec], vehicle: VehicleFile) -> list[VariantSpec]:
    """``variants`` with the vehicle file's ``initial_mass_kg`` (if set) as every mass estimator's starting guess.

    Raises
    ------
    LogError
        The starting guess is outside an estimator's ``mass_bounds_kg``.
    """
    mass = vehicle.initial_mass_kg
    if mass is None:
        return list(variants)
    out = []
    for spec in variants:
        if "initial_mass_kg" in estimator_class(spec.kind).hyperparameter_names():
            spec = replace(spec, params={**spec.params, "initial_mass_kg": mass})
            try:
                create(spec.kind, **spec.resolved_params())
            except ValueError as err:
                raise LogError(f"{vehicle.source}: initial_mass_kg = {mass!r} does not suit estimator "
                               f"{spec.name!r}: {err}") from None
        out.append(spec)
    return out


def run_estimators(log: VehicleLog, vehicle: VehicleFile, variants: list[VariantSpec]) -> pd.DataFrame:
    """Every estimate at the log's rows: ``time_s``, ``<estimator>.mass_kg``, ``<estimator>.slope_deg``.

    One frame per row (Δt of the module docstring), plus one empty frame
    before every row that follows a gap.  True-mass ablation variants
    (``mass_source = "true"``) get the mean of ``mass_ref_kg`` (NaN without it).
    """
    mass_true = float(np.nanmean(log.mass_ref_kg)) if log.mass_ref_kg is not None else np.nan
    params = vehicle.vehicle_params(mass_true)
    if log.traction_given:
        params.update(final_drive=1.0, driveline_efficiency=1.0, wheel_radius_m=1.0, engine_inertia_kgm2=np.nan,
                      gearbox_inertia_kgm2=np.nan, wheel_inertia_kgm2=np.nan)
    stepper = FrameStepper(vehicle_variants(variants, vehicle), {0: params}, 1, signals=log_signals(log))
    intervals = log.sample_intervals_s
    dt = np.r_[np.median(intervals), intervals]
    gaps = np.flatnonzero(log.segment_start[1:]) + 1  # rows after a gap: an empty frame goes before each
    t = np.insert(log.time_s, gaps, 0.5 * (log.time_s[gaps - 1] + log.time_s[gaps]))
    dt = np.insert(dt, gaps, np.median(intervals))
    empty = {name: (False if name in FLAGS else np.nan) for name in SIGNALS + FLAGS}
    signals = {name: np.insert(values, gaps, empty[name]) for name, values in log.signals.items()}
    zeros = np.zeros(len(t), dtype=np.int64)
    outputs = stepper.step_rows(t, dt, zeros, zeros, signals)
    real = np.ones(len(t), dtype=bool)
    real[gaps + np.arange(len(gaps))] = False
    estimates = {"time_s": log.time_s}
    for spec in stepper.bank.variants:
        for output, (suffix, scale, _quantity, _unit) in ESTIMATE_OUTPUTS.items():
            column = estimate_column(spec.name, output)
            if column in outputs:
                estimates[estimate_column(spec.name, suffix)] = outputs[column][real] * scale
    return pd.DataFrame(estimates)


def log_signals(log: VehicleLog) -> set[str]:
    """The frame signals the log measured: those with at least one finite value."""
    return {name for name, values in log.signals.items() if name in SIGNALS and np.isfinite(values).any()}


def support_lines(log: VehicleLog, variants: list[VariantSpec]) -> list[str]:
    """Per variant: which of its quantities the log's signals support, and what is missing for the others."""
    present = log_signals(log)
    lines = []
    for spec in variants:
        missing = supported_quantities(estimator_class(spec.kind), present)
        parts = [quantity if not lack else f"no {quantity} (needs {', '.join(lack)}: NaN)"
                 for quantity, lack in missing.items()]
        lines.append(f"  {spec.name}: {', '.join(parts)}")
    return lines


def score_estimates(estimates: pd.DataFrame, log: VehicleLog, warmup_s: float) -> pd.DataFrame | None:
    """The ``estimate`` metrics per estimator and quantity against the log's references (None without references)."""
    references = {"mass": log.mass_ref_kg, "slope": log.slope_ref_deg}
    scored = log.time_s - log.time_s[0] >= warmup_s
    names = metrics_of("estimate")
    rows = []
    for column in estimates.columns[1:]:
        parsed = parse_column(column)
        estimator, suffix = parsed.variant, parsed.name
        _scale, quantity, unit = next(v[1:] for v in ESTIMATE_OUTPUTS.values() if v[0] == suffix)
        reference = references[quantity]
        if reference is None:
            continue
        error = (estimates[column].to_numpy() - reference)[scored]
        rows.append({"estimator": estimator, "quantity": quantity,
                     **{name: sample_value(name, error) for name in names}, "unit": unit})
    return pd.DataFrame(rows, columns=["estimator", "quantity", *names, "unit"]) if rows else None


@dataclass(frozen=True)
class EstimateResult:
    """What ``massgrade estimate`` did: the log, the estimates, the scores and where they went."""

    log: VehicleLog
    variants: list[VariantSpec]
    estimates: pd.DataFrame
    scores: pd.DataFrame | None
    out_dir: Path

    def report(self) -> str:
        """The lines ``massgrade estimate`` prints."""
        log, intervals = self.log, self.log.sample_intervals_s
        lines = [
            f"{log.source}: {len(log.time_s)} samples over {log.time_s[-1] - log.time_s[0]:.1f} s, "
            f"median interval {np.median(intervals):g} s, {int(log.segment_start.sum()) - 1} gap(s)",
            f"  {'traction_force_n' if log.traction_given else 'engine_torque_nm × gear_ratio'}, acceleration "
            f"{'from accel_mps2' if log.accel_given else 'none (no accel_mps2)'}, slope reference "
            f"{log.slope_reference or 'none'}",
            "what the log's signals let each estimator estimate:",
            *support_lines(log, self.variants),
            "last estimates:",
            self.estimates.iloc[-1, 1:].to_frame("last").to_string(float_format=lambda x: f"{x:.4g}"),
        ]
        if self.scores is not None:
            lines += ["scores (after the warm-up):",
                      self.scores.to_string(index=False, float_format=lambda x: f"{x:.4g}")]
        written = ["estimates.parquet"] + (["scores.csv"] if self.scores is not None else [])
        lines.append(f"wrote {', '.join(str(self.out_dir / name) for name in written)}")
        return "\n".join(lines)


def estimate_vehicle_log(log_path: str | Path, vehicle_path: str | Path, variants: list[VariantSpec] | None,
                         out_dir: Path, warmup_s: float = 60.0, max_gap_s: float | None = None,
                         altitude_window_m: float = 50.0) -> EstimateResult:
    """``massgrade estimate``: read the vehicle file and the log, run the estimators, write and score.

    Parameters
    ----------
    log_path, vehicle_path : path
        The log (CSV or parquet) and the vehicle file (TOML).
    variants : list of VariantSpec or None
        Estimators to run; None: :func:`estimators.bank.default_variants`.
    out_dir : Path
        Gets ``estimates.parquet`` and, with references, ``scores.csv`` (atomic writes;
        without references an older ``scores.csv`` there is removed).
    warmup_s : float
        Seconds after the first sample left out of the scores.
    max_gap_s : float, optional
        Gap threshold (default five median intervals).
    altitude_window_m : float
        Road window of the slope reference from ``altitude_m``.
    """
    if warmup_s < 0 or (max_gap_s is not None and max_gap_s <= 0) or altitude_window_m <= 0:
        raise LogError(f"--warmup-s = {warmup_s!r} must be >= 0, --max-gap-s = {max_gap_s!r} and "
                       f"--altitude-window-m = {altitude_window_m!r} must be > 0")
    vehicle = read_vehicle_file(vehicle_path)
    log = read_vehicle_log(log_path, vehicle, max_gap_s, altitude_window_m)
    variants = default_variants() if variants is None else variants
    estimates = run_estimators(log, vehicle, variants)
    scores = score_estimates(estimates, log, warmup_s)
    out_dir = Path(out_dir)
    write_parquet(out_dir / "estimates.parquet", pa.Table.from_pandas(estimates, preserve_index=False))
    if scores is not None:
        write_csv_atomic(scores, out_dir / "scores.csv")
    else:  # an earlier log's scores would pass for this one's
        (out_dir / "scores.csv").unlink(missing_ok=True)
    return EstimateResult(log, variants, estimates, scores, out_dir)
