"""Frame-derived estimator inputs, each computed at most once per step.

Every estimator of a bank reads the same :class:`~estimators.frame.Frame`
and the same :class:`~estimators.frame.VehicleParams`; the quantities they
derive from them (the regression force of the mass estimators, the
differentiated wheel speed of the slope filters, the dynamic model's
traction and lateral terms) are therefore the same for every variant.
:class:`FrameFeatures` computes each of them lazily, on first use, and
keeps it for the rest of the step.  The bank builds one per step and hands
it to every estimator; an estimator stepped on its own builds its own, so
each quantity has exactly one implementation.

Only quantities that depend on nothing but the frame, the vehicle
constants and the previous wheel speed live here.  Whatever depends on a
variant's hyperparameters or learned state (a mass estimate, a speed
threshold, a filter's state) stays in the estimator, except for the
supervision gates, which are memoised per threshold (:meth:`FrameFeatures.motion_gate`).

The cached arrays are shared between estimators: they are read, never written.
"""

from __future__ import annotations

from functools import cached_property

import numpy as np

from estimators.base import all_finite
from estimators.frame import Frame, VehicleParams
from estimators.vehicle_dynamics import (GRAVITY, axle_side_forces, cornering_drag, lateral_velocity, slip_angle,
                                         yaw_coupling)


def remember_wheel_speed(previous_speed_mps: np.ndarray, frame: Frame) -> None:
    """Keep the active slots' wheel speed (in place) as the previous speed of the next difference."""
    np.copyto(previous_speed_mps, frame.wheel_speed_mps, where=frame.active)


class FrameFeatures:
    """The shared inputs of one step, computed on first access.

    Parameters
    ----------
    frame : Frame
        The step's sensor readings.
    vehicle : VehicleParams
        The per-slot constants the estimators are bound to.
    previous_speed_mps : ndarray (N,) or None
        Wheel speed of the previous step per slot (NaN after a reset or a
        missing reading); needed only by :attr:`speed_rate_mps2`.  It is read
        when that feature is first used, so it must not change during the step.
    """

    def __init__(self, frame: Frame, vehicle: VehicleParams, previous_speed_mps: np.ndarray | None = None):
        self.frame = frame
        self.vehicle = vehicle
        self.previous_speed_mps = previous_speed_mps
        self._motion_gates: dict[tuple[float, bool, bool], np.ndarray] = {}

    # --- longitudinal force balance (mass regressions, dynamic slope model) ---

    @cached_property
    def traction_force_N(self) -> np.ndarray:
        """Wheel tractive force F_t = T·i_g·i_0·η / r_e, N."""
        return self.vehicle.tractive_force(self.frame.engine_torque_Nm, self.frame.gear_ratio)

    @cached_property
    def regression_force_N(self) -> np.ndarray:
        """Force of the mass regression, y = F_t − ½·ρ·C_d·A·v², N."""
        return self.traction_force_N - self.vehicle.drag_force(self.frame.wheel_speed_mps)

    @cached_property
    def rolling_accel_mps2(self) -> np.ndarray:
        """Rolling resistance per unit mass on a flat road, f·g, m/s²."""
        return self.vehicle.rolling_resistance * GRAVITY

    @cached_property
    def excitation_mps2(self) -> np.ndarray:
        """Regressor of the mass regression, φ = a_sen + f·g, m/s²."""
        return self.frame.accel_long_mps2 + self.rolling_accel_mps2

    @cached_property
    def regression_present(self) -> np.ndarray:
        """Active slots whose y and φ are both finite."""
        return self.frame.active & all_finite(self.regression_force_N, self.excitation_mps2)

    def motion_gate(self, min_speed_mps: float, gate_brake: bool, gate_shifting: bool) -> np.ndarray:
        """Slots at or above ``min_speed_mps``, not braking (if ``gate_brake``), not shifting (if ``gate_shifting``).

        Memoised per argument triple: variants with the same supervision share one mask.
        """
        key = (min_speed_mps, gate_brake, gate_shifting)
        if key not in self._motion_gates:
            ok = self.frame.wheel_speed_mps >= min_speed_mps
            if gate_brake:
                ok &= ~self.frame.brake
            if gate_shifting:
                ok &= ~self.frame.shifting
            self._motion_gates[key] = ok
        return self._motion_gates[key]

    # --- slope measurement z = [v_w, a_x] ---

    @cached_property
    def speed_rate_mps2(self) -> np.ndarray:
        """Differentiated wheel speed a_x = (v_k − v_{k−1}) / Δt, m/s² (NaN without a previous speed)."""
        if self.previous_speed_mps is None:
            raise ValueError("FrameFeatures.speed_rate_mps2: previous_speed_mps=None; the backward difference "
                             "of the wheel speed needs the previous step's wheel speed (an (N,) array)")
        return (self.frame.wheel_speed_mps - self.previous_speed_mps) / self.frame.dt_s

    @cached_property
    def measurement_present(self) -> np.ndarray:
        """Active slots with a finite slope measurement z = [v_w, a_x]."""
        return self.frame.active & all_finite(self.frame.wheel_speed_mps, self.speed_rate_mps2)

    @cached_property
    def accel_finite(self) -> np.ndarray:
        """Slots with a finite accelerometer reading a_sen (the kinematic model's input)."""
        return np.isfinite(self.frame.accel_long_mps2)

    # --- lateral and resistance terms of the dynamic slope model (slope_models.DynamicModel) ---

    @cached_property
    def sin_steer(self) -> np.ndarray:
        """sin δ of the front road-wheel angle."""
        return np.sin(self.frame.steering_angle_rad)

    @cached_property
    def _side_forces_per_mass(self) -> tuple[np.ndarray, np.ndarray]:
        """Steady-state axle side forces per unit mass (F_y,f, F_y,r)/m at a_y = v_w r_z, m/s²."""
        lat_accel = self.frame.wheel_speed_mps * self.frame.yaw_rate_radps
        return axle_side_forces(1.0, lat_accel, self.vehicle.cog_to_front_axle_m, self.vehicle.wheelbase_m)

    @cached_property
    def yaw_coupling_mps2(self) -> np.ndarray:
        """v_y·r_z per unit mass (:func:`vehicle_dynamics.yaw_coupling`), m/s².

        v_y from the steady-state single-track model with the nominal
        constants: rear cornering stiffness per unit mass C_r/m = k g l_f / L
        (k the cornering coefficient, the static rear axle load), so
        α_r = a_y / (k g) and v_y = r_z (l_r − v_w² / (k g)).
        """
        veh, yaw = self.vehicle, self.frame.yaw_rate_radps
        rear_stiffness_per_mass = veh.cornering_coefficient * GRAVITY * veh.cog_to_front_axle_m / veh.wheelbase_m
        rear_slip = slip_angle(self._side_forces_per_mass[1], rear_stiffness_per_mass)
        v_y = lateral_velocity(yaw, self.frame.wheel_speed_mps, veh.cog_to_front_axle_m, veh.wheelbase_m, rear_slip)
        return yaw_coupling(1.0, v_y, yaw)

    @cached_property
    def cornering_drag_per_mass_mps2(self) -> np.ndarray:
        """Cornering drag per unit mass F_c / m = (F_y,f / m) sin δ (:func:`vehicle_dynamics.cornering_drag`), m/s²."""
        return cornering_drag(self._side_forces_per_mass[0], self.frame.steering_angle_rad)

    @cached_property
    def aero_coefficient(self) -> np.ndarray:
        """½·C_d·A·ρ, the drag force per squared speed, N·s²/m² (:attr:`VehicleParams.aero_coefficient`)."""
        return self.vehicle.aero_coefficient

    @cached_property
    def traction_known(self) -> np.ndarray:
        """Neither braking (brake force unmeasured) nor shifting (traction interrupted)."""
        return ~self.frame.brake & ~self.frame.shifting
