"""The kernel families: which estimator classes a kernel steps, their packed state, parameters and outputs.

A :class:`Family` steps the variants of its classes together: their learned
state is packed into one float array (V, F, S) (and one bool array for the
latched flags), each estimator's state attributes becoming views of its row
j, so the numpy reference (``reset``, a numpy ``step``) and the kernel work
on the same memory.  Only the exact classes listed have kernels: a subclass
(a user's plugin) may change the step and runs its own numpy ``step``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from collections.abc import Callable

import numpy as np

from estimators.base import FLAG_OUTPUTS, Estimator
from estimators.joint import CalibratedJointEKF, JointEKF
from estimators.joint.law import MASS_SCALE_KG
from estimators.kernels.inputs import RowInputs, kernel_array
from estimators.kernels.joint import JOINT_PARAMS, joint_rows
from estimators.kernels.mass import (EXCITED_PARAMS, OFFSET_PARAMS, RLS_MF_PARAMS, RLS_PARAMS, SCALED_OFFSET_PARAMS,
                                     SCALED_RLS_PARAMS, excited_rows, offset_rows, rls_mf_rows, rls_rows)
from estimators.kernels.slope import FILTER_PARAMS, IMM_PARAMS, filter_rows, imm_rows
from estimators.kernels.transient import SHIFT_PARAMS, SHIFT_STATE, shift_rows
from estimators.mass import (FFRLS, MFFRLS, ExcitedMFFRLS, MFFRLSOffset, RLSMultipleForgetting, ScaledMFFRLS,
                             ScaledMFFRLSOffset, ShiftMass)
from estimators.slope import CKFDynamic, CKFKinematic, EKFDynamic, EKFKinematic, IMMCKF
from estimators.slope.algebra import CUBATURE, LINEARISED
from estimators.slope.models import DynamicModel, KinematicModel


@dataclass(frozen=True)
class Field:
    """One state attribute (a dotted path on the estimator) and its shape per slot (``()``: one row)."""

    path: str
    shape: tuple[int, ...] = ()

    @property
    def rows(self) -> int:
        """Rows of the packed array it takes."""
        return int(np.prod(self.shape, dtype=int))

    def get(self, est: Estimator) -> np.ndarray:
        """The attribute's array."""
        obj = est
        for part in self.path.split("."):
            obj = getattr(obj, part)
        return obj

    def set(self, est: Estimator, view: np.ndarray) -> None:
        """Make ``view`` the attribute (the Gaussian filters rebind their row views too)."""
        if self.path == "state_":
            est._bind_state(view)
            return
        *owners, name = self.path.split(".")
        obj = est
        for part in owners:
            obj = getattr(obj, part)
        setattr(obj, name, view)


@dataclass(frozen=True)
class Family:
    """A kernel and the classes it steps.

    Attributes
    ----------
    name : str
    classes : tuple of type
        The estimator classes (exact types) the kernel implements.
    floats, flags : tuple of Field
        The packed float and bool state.
    columns : tuple of str
        Names of the kernel's parameter columns (e.g. :data:`~estimators.kernels.mass.RLS_PARAMS`).
    params : callable
        Estimator -> its parameter row, one value per column.
    run : callable
        (floats, flags, params, inputs, mass) -> {output: (V, R) array}; ``mass`` (V, R) for the
        families that need it (NaN rows for variants without a mass), else None.
    needs_mass : bool
    composed : callable or None
        Estimator -> whether its bound components are the ones the kernel implements (a filter
        whose model was swapped after ``bind`` runs its numpy step).
    """

    name: str
    classes: tuple[type, ...]
    floats: tuple[Field, ...]
    flags: tuple[Field, ...]
    columns: tuple[str, ...]
    params: Callable[[Estimator], tuple[float, ...]]
    run: Callable[..., dict[str, np.ndarray]]
    needs_mass: bool = False
    composed: Callable[[Estimator], bool] | None = None

    def steps(self, est: Estimator) -> bool:
        """The kernel computes ``est``'s step: its exact class is the family's and its components are the kernel's."""
        return type(est) in self.classes and (self.composed is None or self.composed(est))


def _outputs(names: tuple[str, ...], shape: tuple[int, int]) -> dict[str, np.ndarray]:
    """Fresh output arrays (V, R), float64 for the estimates, bool for the flags (``FLAG_OUTPUTS``; two
    allocations)."""
    is_flag = [name in FLAG_OUTPUTS for name in names]
    estimates = iter(np.empty((len(names) - sum(is_flag), *shape)))
    raised = iter(np.empty((sum(is_flag), *shape), dtype=bool))
    return {name: next(raised) if flag else next(estimates) for name, flag in zip(names, is_flag)}


_MASS_OUT = ("mass_kg", "mass_var_kg2")


def _rls_params(est: FFRLS) -> tuple[float, ...]:
    """The :data:`~estimators.kernels.mass.RLS_PARAMS` row."""
    huber_c = getattr(est, "huber_c", np.inf)  # FFRLS and the scaled kinds have none: c = ∞ gives ψ = 1 exactly
    return (est.forgetting, huber_c, *est.mass_bounds_kg, est.min_speed_mps, est.min_excitation_mps2,
            est.gate_brake, est.gate_shifting, est.require_sign_agreement, est.residual_std**2)


def _offset_params(est: MFFRLSOffset) -> tuple[float, ...]:
    """The :data:`~estimators.kernels.mass.OFFSET_PARAMS` row."""
    prior_m, prior_c = est.prior_information_
    return (*_rls_params(est), prior_m, prior_c, est.initial_mass_kg, est.offset_min_spread_mps2**2,
            est.offset_min_samples)


def _scale_params(est) -> tuple[float, float]:
    """k_H and γ = 1 − λ_s of a scaled kind."""
    return est.huber_k, 1.0 - est.scale_forgetting


def _rls_mf_params(est: RLSMultipleForgetting) -> tuple[float, ...]:
    """The :data:`~estimators.kernels.mass.RLS_MF_PARAMS` row."""
    lam1, lam2 = est.forgetting_mass, est.forgetting_grade
    return (lam1, lam2, *est.mass_bounds_kg, est.min_speed_mps, est.gate_brake, est.gate_shifting,
            est.residual_std**2, float(np.sqrt(lam1 * lam2)), math.sin(est.slope_bound_rad))


def _compensator(weights: tuple[float, float] | None) -> tuple[float, ...]:
    """(on, w₀, w₁) of a dynamic model's compensator (``DynamicModel.spread_weights``)."""
    w0, w1 = weights if weights is not None else (0.0, 0.0)
    return (weights is not None, w0, w1)


def _filter_params(est) -> tuple[float, ...]:
    """The :data:`~estimators.kernels.slope.FILTER_PARAMS` row."""
    q_v, q_b = est.process_noise
    return (est.algebra is LINEARISED, est.model_.needs_mass,
            *_compensator(getattr(est.model_, "spread_weights", None)), q_v, q_b, *_gaussian_params(est))


def _gaussian_params(est) -> tuple[float, ...]:
    """Q basis, R, gate, monitor threshold and prior variances, shared by both slope families."""
    r_v, r_a = est.measurement_noise
    lower, upper = est.gate
    speed_var, slope_var = est.prior_variances
    return (est.process_noise_basis == "second", r_v, r_a, lower, upper, est.monitor_.threshold_s, speed_var,
            slope_var)


def _imm_params(est: IMMCKF) -> tuple[float, ...]:
    """The :data:`~estimators.kernels.slope.IMM_PARAMS` row."""
    q_v0, q_b0 = est.process_noise
    q_v1, q_b1 = est.dynamic_process_noise if est.dynamic_process_noise is not None else est.process_noise
    (p00, p01), (p10, p11) = est.transition
    return (*_compensator(est.models_[1].spread_weights), q_v0, q_b0, q_v1, q_b1, *_gaussian_params(est),
            p00, p01, p10, p11, *est.initial_mode_probabilities)


def _run_rls(floats, flags, params, inputs: RowInputs, mass) -> dict[str, np.ndarray]:
    out = _outputs((*_MASS_OUT, "updated", "gated"), (len(params), inputs.n_rows))
    rls_rows(floats, params, inputs.slots, inputs.speed, inputs.brake, inputs.shifting, inputs.force, inputs.excitation,
             inputs.regression_present, *out.values())
    return out


def _run_excited(floats, flags, params, inputs: RowInputs, mass) -> dict[str, np.ndarray]:
    out = _outputs((*_MASS_OUT, "updated", "gated"), (len(params), inputs.n_rows))
    excited_rows(floats, params, inputs.slots, inputs.dt, inputs.active, inputs.speed, inputs.brake, inputs.shifting,
                 inputs.force, inputs.excitation, inputs.regression_present, *out.values())
    return out


def _run_offset(floats, flags, params, inputs: RowInputs, mass) -> dict[str, np.ndarray]:
    out = _outputs((*_MASS_OUT, "offset_mps2", "updated", "gated"), (len(params), inputs.n_rows))
    offset_rows(floats, flags, params, inputs.slots, inputs.speed, inputs.brake, inputs.shifting, inputs.force,
                inputs.excitation, inputs.regression_present, *out.values())
    return out


def _run_rls_mf(floats, flags, params, inputs: RowInputs, mass) -> dict[str, np.ndarray]:
    out = _outputs((*_MASS_OUT, "slope_rad", "slope_var_rad2", "updated", "gated"),
                   (len(params), inputs.n_rows))
    rls_mf_rows(floats, params, inputs.slots, inputs.dt, inputs.active, inputs.speed, inputs.brake, inputs.shifting,
                inputs.force, inputs.rolling_accel, *out.values())
    return out


def _shift_params(est: ShiftMass) -> tuple[float, ...]:
    """The :data:`~estimators.kernels.transient.SHIFT_PARAMS` row."""
    return (est.block_s, est.shift_edge_s, est.min_snr, est.wheel_speed_std_mps**2, est.force_std_N**2, est.huber_k,
            est.min_events, est.max_relative_std, est.max_clutch_slip, est.min_speed_mps, *est.mass_bounds_kg)


def _run_shift(floats, flags, params, inputs: RowInputs, mass) -> dict[str, np.ndarray]:
    out = _outputs(ShiftMass.outputs, (len(params), inputs.n_rows))
    shift_rows(floats, flags, params, inputs.slots, inputs.t, inputs.dt, inputs.active, inputs.speed, inputs.brake,
               inputs.shifting, inputs.traction, inputs.gear_ratio, inputs.engine_speed, *inputs.drivetrain,
               *out.values())
    return out


def _joint_params(est: JointEKF) -> tuple[float, ...]:
    """The :data:`~estimators.kernels.joint.JOINT_PARAMS` row (limits and bounds as ``JointEKF`` computes them)."""
    theta_lower, theta_upper = MASS_SCALE_KG / np.array(est.mass_bounds_kg)[::-1]
    limits = (est.support_ratio * est.prior_std) ** 2
    return (*est.measurement_noise, *est.gate, *est.process_noise, theta_lower, theta_upper, *limits,
            isinstance(est, CalibratedJointEKF), est.accel_input_std)


def _run_joint(floats, flags, params, inputs: RowInputs, mass) -> dict[str, np.ndarray]:
    out = _outputs(JointEKF.outputs, (len(params), inputs.n_rows))
    law = inputs.joint_law
    spread = inputs.dt[None, :] * params[:, JOINT_PARAMS.index("accel_input_std"), None]
    # (Δt σ_in)² with pow (an array exponent), as the reference's float ** 2; squaring differs in the last bit
    kinematic_noise = np.power(spread, np.full_like(spread, 2.0))
    joint_rows(floats, params, inputs.slots, inputs.dt, inputs.active, inputs.speed, law.mode,
               *(kernel_array(values, np.float64) for values in (law.force_N, law.rotating_mass_kg, law.aero,
                                                                   law.rolling, law.yaw_coupling, law.cornering,
                                                                   law.accel, law.pitch)),
               kernel_array(law.lateral_assumed, np.bool_), kinematic_noise, *out.values())
    return out


def _slope_inputs(inputs: RowInputs) -> tuple[np.ndarray, ...]:
    return (inputs.slots, inputs.dt, inputs.active, inputs.speed, inputs.accel, inputs.traction, inputs.yaw_coupling,
            inputs.cornering, inputs.aero, inputs.rolling, inputs.sin_steer, inputs.traction_known)


def _run_filters(floats, flags, params, inputs: RowInputs, mass) -> dict[str, np.ndarray]:
    out = _outputs(("slope_rad", "slope_var_rad2", "updated", "gated", "reset"), (len(params), inputs.n_rows))
    filter_rows(floats, params, mass, *_slope_inputs(inputs), *out.values())
    return out


def _run_imm(floats, flags, params, inputs: RowInputs, mass) -> dict[str, np.ndarray]:
    out = _outputs(("slope_rad", "slope_var_rad2", "p_kinematic", "p_dynamic", "updated", "gated", "reset"),
                   (len(params), inputs.n_rows))
    imm_rows(floats, params, mass, *_slope_inputs(inputs), *out.values())
    return out


def _standard_filter(est) -> bool:
    return type(est.model_) is (DynamicModel if est.needs_mass else KinematicModel) and est.algebra in (CUBATURE,
                                                                                                       LINEARISED)


def _standard_imm(est: IMMCKF) -> bool:
    return tuple(map(type, est.models_)) == (KinematicModel, DynamicModel) and est.algebra is CUBATURE


_OFFSET_FIELDS = tuple(Field(name) for name in ("theta_", "c_", "J00_", "J01_", "J11_", "phi_count_", "phi_sum_",
                                               "phi_sq_sum_"))
_JOINT_FIELDS = (Field("x_", (4,)), Field("P_", (4, 4)))
_GAUSSIAN_CLOCKS = (Field("prev_speed_"), Field("monitor_.rejected_s_"))

#: Every kernel family, mass families first (the slope families read their masses).
FAMILIES: tuple[Family, ...] = (
    Family("rls", (FFRLS, MFFRLS), (Field("theta_"), Field("P_")), (), RLS_PARAMS, _rls_params, _run_rls),
    Family("offset", (MFFRLSOffset,), _OFFSET_FIELDS, (Field("offset_free_"),), OFFSET_PARAMS, _offset_params,
           _run_offset),
    Family("rls_scaled", (ScaledMFFRLS,), (Field("theta_"), Field("P_"), Field("residual_mad_")), (),
           SCALED_RLS_PARAMS, lambda est: (*_rls_params(est), *_scale_params(est)), _run_rls),
    Family("offset_scaled", (ScaledMFFRLSOffset,), (*_OFFSET_FIELDS, Field("residual_mad_")), (Field("offset_free_"),),
           SCALED_OFFSET_PARAMS, lambda est: (*_offset_params(est), *_scale_params(est)), _run_offset),
    Family("rls_excited", (ExcitedMFFRLS,),
           tuple(Field(name) for name in ("theta_", "P_", "force_hp_", "excitation_hp_", "previous_force_",
                                          "previous_excitation_")), (),
           EXCITED_PARAMS, lambda est: (*_rls_params(est), est.highpass_time_constant_s), _run_excited),
    Family("rls_mf", (RLSMultipleForgetting,),
           tuple(Field(name) for name in ("theta1_", "theta2_", "P00_", "P01_", "P11_", "prev_speed_")), (),
           RLS_MF_PARAMS, _rls_mf_params, _run_rls_mf),
    Family("shift", (ShiftMass,), tuple(Field(f"{name}_") for name in SHIFT_STATE),
           (Field("prev_valid_"), Field("last_valid_")), SHIFT_PARAMS, _shift_params, _run_shift),
    Family("joint", (JointEKF,), _JOINT_FIELDS, (), JOINT_PARAMS, _joint_params, _run_joint),
    Family("joint_calibrated", (CalibratedJointEKF,), (*_JOINT_FIELDS, Field("torque_gain_"), Field("gain_ratio_min_")),
           (), JOINT_PARAMS, _joint_params, _run_joint),
    Family("filter", (CKFKinematic, CKFDynamic, EKFKinematic, EKFDynamic), (Field("state_", (5,)), *_GAUSSIAN_CLOCKS),
           (), FILTER_PARAMS, _filter_params, _run_filters, needs_mass=True, composed=_standard_filter),
    Family("imm", (IMMCKF,), (Field("state_", (5, 2)), Field("mu_", (2,)), *_GAUSSIAN_CLOCKS), (), IMM_PARAMS,
           _imm_params, _run_imm, needs_mass=True, composed=_standard_imm),
)
#: The family of each class with a kernel.
FAMILY_OF: dict[type, Family] = {cls: family for family in FAMILIES for cls in family.classes}
