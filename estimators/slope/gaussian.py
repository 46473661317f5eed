"""What every slope filter shares: its hyperparameters, its Gaussian state over slots, its measurement.

The state of a filter over N slots (or a stack of M filters over N slots)
is one (5, N) or (5, M, N) array ``state_`` with rows v, β, P00, P01, P11
(the layout of :mod:`estimators.slope.algebra`); the rows are also bound
as views ``v_ … P11_``.  The measurement is z = (v_w, a_x) with
a_x = (v_{w,k} − v_{w,k−1})/Δt (:mod:`estimators.slope.models`).  The first
usable wheel speed after a reset initialises v; a_x needs two consecutive
wheel speeds, so a filter starts updating one step later.

Process noise is read per filter step (``process_noise_basis="step"``, the
paper: Q = diag(q)) or as spectral densities (``"second"``: q_v for the
unmodelled acceleration, m²/s³; q_β for the rate at which the grade
changes, rad²/s; Q_k = diag(q)·Δt_k).  The paper's values were given per
step of an unstated sample time; how they read at 10 Hz is in
docs/findings/slope_filters.md.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import ClassVar

import numpy as np

from estimators.base import Estimator, require, require_pair
from estimators.features import FrameFeatures, remember_wheel_speed
from estimators.frame import Frame
from estimators.slope.gate import PAPER_GATE, ChiSquareGate
from estimators.slope.monitor import DEFAULT_RESET_AFTER_S, DivergenceMonitor

#: Paper §5.1 (Liu 2025): diagonal of Q for [v_x, β], per step.
PAPER_PROCESS_NOISE = (0.95, 1e-4)
#: Paper §5.1: diagonal of R for [v_w, a_x].
PAPER_MEASUREMENT_NOISE = (1e-3, 1e-3)
#: How ``process_noise`` is read: per filter step (the paper) or per second (spectral densities).
NOISE_BASES = ("step", "second")


class GaussianSlopeEstimator(Estimator):
    """Hyperparameters, state layout, measurement and components shared by the slope filters.

    Parameters
    ----------
    process_noise : (float, float)
        Diagonal of Q for [v_x, β] (paper: 0.95, 1e-4 per step).
    measurement_noise : (float, float)
        Diagonal of R for [v_w, a_x] (paper: 1e-3, 1e-3).
    gate : (float, float)
        NIS bounds of the :class:`~estimators.slope.gate.ChiSquareGate` (paper: 0.02, 4.605).
    initial_speed_var, initial_slope_std_rad : float
        Prior variance of v_x (m²/s²) and prior standard deviation of β (rad) of a new
        truck, and of a re-initialised one.
    process_noise_basis : {"step", "second"}
        "step": Q = diag(process_noise) every step; "second": process_noise holds
        spectral densities (m²/s³, rad²/s) and Q = diag(process_noise)·Δt.
    reset_after_s : float
        Consecutive time of rejected measurements after which the
        :class:`~estimators.slope.monitor.DivergenceMonitor` re-initialises a slot, s (inf: never).

    Attributes
    ----------
    state_ : ndarray (5, ...) with views v_, b_, P00_, P01_, P11_
        Mean [v, β] (m/s, rad; v is NaN until the first wheel speed) and covariance entries.
    prev_speed_ : ndarray (N,)
        Previous wheel speed, for a_x, m/s.
    gate_ : ChiSquareGate
        The gate built from ``gate``.
    monitor_ : DivergenceMonitor
        The monitor built from ``reset_after_s``, with its clock per slot.
    """

    quantity = "slope"
    #: the dynamic model falls back to the kinematic law (the accelerometer) where its torque or lateral terms are
    #: missing, so every slope filter needs the accelerometer
    requires: ClassVar[Mapping[str, tuple[str, ...]]] = {"slope": ("wheel_speed_mps", "accel_long_mps2")}

    def __init__(self, process_noise=PAPER_PROCESS_NOISE, measurement_noise=PAPER_MEASUREMENT_NOISE,
                 gate=PAPER_GATE, initial_speed_var: float = 1.0, initial_slope_std_rad: float = 0.05,
                 process_noise_basis: str = "step", reset_after_s: float = DEFAULT_RESET_AFTER_S):
        owner = type(self).__name__
        self.process_noise = require_pair(owner, "process_noise", process_noise)
        require(process_noise_basis in NOISE_BASES, owner, "process_noise_basis", process_noise_basis,
                f"one of {NOISE_BASES}")
        self.process_noise_basis = process_noise_basis
        self.measurement_noise = require_pair(owner, "measurement_noise", measurement_noise)
        checked_gate = ChiSquareGate.from_hyperparameter(owner, gate)
        self.gate = (checked_gate.lower, checked_gate.upper)
        require(initial_speed_var > 0, owner, "initial_speed_var", initial_speed_var, "a positive variance")
        require(initial_slope_std_rad > 0, owner, "initial_slope_std_rad", initial_slope_std_rad, "a positive std")
        self.initial_speed_var = initial_speed_var
        self.initial_slope_std_rad = initial_slope_std_rad
        try:
            reset_s = float(reset_after_s)
        except (TypeError, ValueError):
            reset_s = np.nan
        require(reset_s > 0, owner, "reset_after_s", reset_after_s, "a positive time in s (inf: never reset)")
        self.reset_after_s = reset_s

    def step_process_noise(self, dt: float, levels: tuple[float, float] | None = None) -> tuple[float, float]:
        """Diagonal of Q for a step of ``dt`` s from ``levels`` (default ``process_noise``) and the noise basis."""
        q_v, q_b = self.process_noise if levels is None else levels
        return (q_v, q_b) if self.process_noise_basis == "step" else (q_v * dt, q_b * dt)

    @property
    def prior_variances(self) -> tuple[float, float]:
        """(P00, P11) of a new or re-initialised slot: m²/s², rad²."""
        return self.initial_speed_var, self.initial_slope_std_rad**2

    def _features(self, frame: Frame, features: FrameFeatures | None) -> FrameFeatures:
        """The step's shared inputs: ``features`` when given (by the bank), else this filter's own."""
        return FrameFeatures(frame, self.vehicle_, self.prev_speed_) if features is None else features

    def _measurements(self, features: FrameFeatures, speed_state: np.ndarray) -> tuple[np.ndarray, ...]:
        """z = (v_w, a_x) and the mask of slots with a usable z.

        Also initialises v in rows of ``speed_state`` that are NaN (fresh slots)
        and remembers the wheel speed for the next difference.
        """
        frame = features.frame
        z_speed, z_accel = frame.wheel_speed_mps, features.speed_rate_mps2
        fresh = frame.active & np.isnan(speed_state) & np.isfinite(z_speed)
        np.copyto(speed_state, z_speed, where=fresh)
        remember_wheel_speed(self.prev_speed_, frame)
        return z_speed, z_accel, features.measurement_present

    def _checked_mass(self, model, mass_kg: np.ndarray | None) -> np.ndarray | None:
        """``mass_kg``; ValueError when ``model`` needs it and it is None."""
        if model.needs_mass and mass_kg is None:
            raise ValueError(f"{type(self).__name__}.step: the dynamic model needs mass_kg (an (N,) array)")
        return mass_kg

    def _allocate_gaussian(self, shape: tuple[int, ...]) -> None:
        """``state_`` of shape (5, *shape) with its row views, two step buffers, and the gate and monitor."""
        self._bind_state(np.empty((5, *shape)))
        self._prior = np.empty_like(self.state_)
        self._posterior = np.empty_like(self.state_)
        self.prev_speed_ = np.empty(shape[-1])
        self.gate_ = ChiSquareGate(*self.gate)
        self.monitor_ = DivergenceMonitor(self.reset_after_s)
        self.monitor_.allocate(shape[-1])

    def _bind_state(self, state: np.ndarray) -> None:
        """Make ``state`` (5, ...) the filter's ``state_`` and bind the row views ``v_ … P11_`` to it."""
        self.state_ = state
        self.v_, self.b_, self.P00_, self.P01_, self.P11_ = state

    def __setstate__(self, state: dict) -> None:
        """Unpickling (a run's checkpoint) copies ``v_ … P11_`` apart from ``state_``: rebind the views."""
        self.__dict__.update(state)
        if "state_" in state:
            self._bind_state(self.state_)

    def _reset_gaussian(self, slots: np.ndarray) -> None:
        """v = NaN (set by the next wheel speed), β = 0, P = diag(prior_variances) in ``slots``."""
        speed_var, slope_var = self.prior_variances
        prior = (np.nan, 0.0, speed_var, 0.0, slope_var)
        self.state_[..., slots] = np.reshape(prior, (5,) + (1,) * (self.state_.ndim - 1))
        self.prev_speed_[slots] = np.nan
        self.monitor_.reset(slots)

    def _store(self, valid: np.ndarray, accept: np.ndarray) -> None:
        """Keep the prediction where ``valid``, the correction where ``accept`` (one copy each)."""
        np.copyto(self.state_, self._prior, where=valid)
        np.copyto(self.state_, self._posterior, where=accept)

    def _recover_diverged(self, valid: np.ndarray, accept: np.ndarray, dt: float, law,
                          z_speed: np.ndarray, z_accel: np.ndarray) -> np.ndarray:
        """Run the monitor on this step's verdicts and re-initialise the slots that diverged; their mask."""
        diverged = self.monitor_.diverged(valid, accept, dt)
        self.monitor_.reinitialise(self.state_, diverged, law, z_speed, z_accel, self.prior_variances)
        return diverged
