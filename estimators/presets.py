"""Named hyperparameter sets (presets) of the estimator kinds, defined once.

An experiment's ``[[estimators]]`` table names one with ``preset = "tuned"``;
its explicit ``params`` override single keys of it
(:meth:`estimators.bank.VariantSpec.resolved_params`).

``"paper"`` — every built-in kind with the registry's paper defaults
(:data:`estimators.registry.REGISTRY`, Liu 2025 §5.1).

``"tuned"`` — the slope filters (ckf_*, ekf_*, imm_ckf) for 10 Hz frames from
the bench's wheel-speed sensor, derived from the sensor model:

* Q as spectral densities (``process_noise_basis="second"``, Q_k = q·Δt):
  q_v = 1e-2 m²/s³, unmodelled acceleration of about 0.1 m/s per √s
  (accelerometer noise and pitch, torque noise and latency, rotating inertia);
  q_β = 1e-4 rad²/s, the grade may change by 0.01 rad per √s (a 60 m vertical
  curve between grades 5 % apart at 15 m/s).
* R of z = [v_w, (v_w,k − v_w,k−1)/Δt] from the wheel-speed noise σ_v and
  resolution ρ: σ² = σ_v² + ρ²/12 and 2σ²/Δt² (:func:`wheel_speed_measurement_noise`
  at σ_v = 0.02 m/s, ρ = 0.01 m/s, Δt = 0.1 s, to six significant digits).
  It ignores that the differentiated speed is correlated with v_w and with
  its own previous value.
* χ² gate (0, 13.82): no lower bound, upper bound the 99.9 % quantile of χ²₂,
  so only noise bursts and faults are rejected.
* imm_ckf adds a Markov chain [[0.995, 0.005], [0.005, 0.995]] per step
  (mean sojourn 20 s at 10 Hz) and uses the same Q for both models.

A plugin class may offer presets of its own in a class attribute
``presets = {"name": {hyperparameter: value}}``.
"""

from __future__ import annotations

from collections.abc import Mapping

from estimators.registry import REGISTRY, estimator_class

#: Wheel-speed noise and resolution the tuned R is derived from (runner defaults), m/s.
WHEEL_SPEED_NOISE_MPS = 0.02
WHEEL_SPEED_RESOLUTION_MPS = 0.01
#: Frame interval the tuned R is derived for, s.
STEP_S = 0.1


def wheel_speed_measurement_noise(noise_mps: float = WHEEL_SPEED_NOISE_MPS,
                                  resolution_mps: float = WHEEL_SPEED_RESOLUTION_MPS,
                                  step_s: float = STEP_S) -> tuple[float, float]:
    """R = (σ², 2σ²/Δt²) of z = [v_w, (v_w,k − v_w,k−1)/Δt], with σ² = σ_v² + ρ²/12 (m²/s², m²/s⁴)."""
    var = noise_mps**2 + resolution_mps**2 / 12.0
    return var, 2.0 * var / step_s**2


#: The tuned R: :func:`wheel_speed_measurement_noise` to six significant digits, m²/s² and m²/s⁴.
TUNED_MEASUREMENT_NOISE = (0.000408333, 0.0816667)
#: Hyperparameters shared by every tuned slope filter.
TUNED_SLOPE: Mapping[str, object] = {
    "process_noise": (1e-2, 1e-4),
    "process_noise_basis": "second",
    "measurement_noise": TUNED_MEASUREMENT_NOISE,
    "gate": (0.0, 13.82),
}
#: The tuned IMM adds its Markov chain.
TUNED_IMM: Mapping[str, object] = {**TUNED_SLOPE, "transition": ((0.995, 0.005), (0.005, 0.995))}

#: Single-model slope filters the "tuned" preset applies to.
SLOPE_FILTER_KINDS = ("ckf_kinematic", "ckf_dynamic", "ekf_kinematic", "ekf_dynamic")
#: Preset name -> kind -> hyperparameters, for the built-in kinds.
PRESETS: Mapping[str, Mapping[str, Mapping[str, object]]] = {
    "paper": {kind: defaults for kind, (_cls, defaults) in REGISTRY.items()},
    "tuned": {**{kind: TUNED_SLOPE for kind in SLOPE_FILTER_KINDS}, "imm_ckf": TUNED_IMM},
}


def presets_of(kind: str) -> dict[str, Mapping[str, object]]:
    """Preset name -> hyperparameters, of every preset ``kind`` has (built-in ones, then its class's own)."""
    found = {name: table[kind] for name, table in PRESETS.items() if kind in table}
    return {**found, **estimator_class(kind).presets}


def preset_params(kind: str, preset: str) -> dict[str, object]:
    """The hyperparameters of ``preset`` for ``kind``.

    Raises
    ------
    ValueError
        ``kind`` has no such preset; the message lists the presets it has.
    """
    available = presets_of(kind)
    if preset not in available:
        raise ValueError(f"estimator kind {kind!r} has no preset {preset!r}; its presets: "
                         f"{', '.join(sorted(available)) or 'none'}")
    return dict(available[preset])
