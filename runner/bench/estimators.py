"""Benchmark: truck-steps/s of every registered estimator against its per-truck reference.

``run_benchmark`` steps each estimator on a synthetic log (estimators.synthetic)
at several fleet sizes N and times its per-truck twin (filterpy for the slope
filters, a scalar loop for the RLS mass estimators) on fewer steps in the same run.
An estimator without a twin would report reference=nan.  Every
rate is the best of ``repeats`` timings (the minimum time is the least
disturbed by other processes, so the speed-up ratio is stable).  The output
then gives the whole default bank (:func:`estimators.bank.default_variants`)
per step and ends with one line per estimator at N = 1000::

    bank=default N=1000 ms_per_step=…
    estimator=imm_ckf N=1000 truck_steps_per_s=… reference=… speedup=…
"""

from __future__ import annotations

import time

import numpy as np

from estimators.bank import EstimatorBank
from estimators.frame import VEHICLE_FIELDS
from estimators.reference.filterpy_twins import IMMTwin, SlopeTwin
from estimators.reference.rls_loop import ScalarMFFRLS, ScalarMFFRLSOffset, ScalarRLSMultipleForgetting
from estimators.registry import REGISTRY, create
from estimators.synthetic import paper_truck, synthesize


def _log(n: int, n_steps: int):
    veh = paper_truck(n, 6000.0 + 5000.0 * np.random.default_rng(0).random(n))
    off = np.linspace(0, 2, n)
    return synthesize(veh, n_steps * 0.1, 0.1, speed=lambda t: 9 + off + 1.5 * np.sin(t / 4 + off),
                      slope=lambda t: 0.04 * np.sin(t / 15 + off), curvature=lambda t: np.sin(t / 2 + off) / 40,
                      accel_noise_std=0.02, speed_noise_std=0.003, torque_noise_rel=0.01)


def _twin_factory(kind: str, est):
    if kind in ("ffrls", "mffrls"):
        huber = est.huber_c if kind == "mffrls" else None
        return lambda row: (lambda t: (lambda f, i, m: t.step(f, i, row)))(ScalarMFFRLS(est.get_params(), huber))
    if kind == "mffrls_offset":
        return lambda row: (lambda t: (lambda f, i, m: t.step(f, i, row)))(ScalarMFFRLSOffset(est.get_params()))
    if kind == "rls_mf":
        return lambda row: (lambda t: (lambda f, i, m: t.step(f, i, row)))(
            ScalarRLSMultipleForgetting(est.get_params()))
    if kind == "imm_ckf":
        return lambda row: IMMTwin(est.get_params(), row).step
    if kind in ("ckf_kinematic", "ckf_dynamic", "ekf_kinematic", "ekf_dynamic"):
        method, model = kind.split("_")
        return lambda row: SlopeTwin(method, model, est.get_params(), row).step
    return None


def _best_time(run, repeats: int) -> float:
    """Shortest wall time of ``repeats`` calls of ``run()`` (each call builds its own fresh state)."""
    best = float("inf")
    for _ in range(repeats):
        step_all = run()
        start = time.perf_counter()
        step_all()
        best = min(best, time.perf_counter() - start)
    return best


def _time_batched(kind: str, log, n_steps: int, repeats: int) -> float:
    mass = log.vehicle.mass_true_kg
    frames = [log.frame(k) for k in range(n_steps)]

    def run():
        est = create(kind).bind(log.vehicle)
        return lambda: [est.step(frame, mass) for frame in frames]

    return n_steps * log.vehicle.n_slots / _best_time(run, repeats)


def _time_bank(log, n_steps: int, repeats: int) -> float:
    """Milliseconds per step of the default bank over the log's N slots."""
    frames = [log.frame(k) for k in range(n_steps)]

    def run():
        bank = EstimatorBank.default().bind(log.vehicle)
        return lambda: [bank.step(frame) for frame in frames]

    return 1e3 * _best_time(run, repeats) / n_steps


def _time_reference(kind: str, n_steps: int, repeats: int) -> float:
    log = _log(4, n_steps)
    if _twin_factory(kind, create(kind)) is None:
        return float("nan")
    rows = [{f: float(getattr(log.vehicle, f)[i]) for f in VEHICLE_FIELDS} for i in range(4)]
    frames = [log.frame(k) for k in range(n_steps)]

    def run():
        factory = _twin_factory(kind, create(kind))
        steps = [factory(row) for row in rows]
        return lambda: [step(frame, i, log.vehicle.mass_true_kg[i]) for frame in frames for i, step in enumerate(steps)]

    return n_steps * 4 / _best_time(run, repeats)


def run_benchmark(sizes=(1, 100, 1000, 10000), n_steps: int = 200, reference_steps: int = 200,
                  kinds=None, verbose: bool = True, repeats: int = 3) -> list[dict]:
    """Truck-steps/s per estimator and fleet size, with the per-truck reference and the speed-up.

    Returns one dict per (estimator, N): estimator, N, truck_steps_per_s, reference, speedup;
    plus, when N = 1000 is among ``sizes``, one dict with bank="default", N, ms_per_step.
    """
    kinds = list(REGISTRY) if kinds is None else list(kinds)
    reference = {kind: _time_reference(kind, reference_steps, repeats) for kind in kinds}
    rows = []
    bank_ms = None
    for n in sizes:
        log = _log(n, n_steps)
        if n == 1000:
            bank_ms = _time_bank(log, n_steps, repeats)
        for kind in kinds:
            rate = _time_batched(kind, log, n_steps, repeats)
            rows.append({"estimator": kind, "N": n, "truck_steps_per_s": rate, "reference": reference[kind],
                         "speedup": rate / reference[kind]})
    if verbose:
        for r in rows:
            if r["N"] != 1000:
                print(f"estimator={r['estimator']} N={r['N']} truck_steps_per_s={r['truck_steps_per_s']:.3g}")
        if bank_ms is not None:
            print(f"bank=default N=1000 ms_per_step={bank_ms:.3g}")
        for r in rows:
            if r["N"] == 1000:
                print(f"estimator={r['estimator']} N=1000 truck_steps_per_s={r['truck_steps_per_s']:.3g} "
                      f"reference={r['reference']:.3g} speedup={r['speedup']:.3g}")
    if bank_ms is not None:
        rows.append({"bank": "default", "N": 1000, "ms_per_step": bank_ms})
    return rows


if __name__ == "__main__":
    run_benchmark()
