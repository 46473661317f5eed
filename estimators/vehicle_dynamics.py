"""The terms of a truck's body-frame longitudinal balance, one definition for plant, sensors and estimators.

With the rotating inertia of the driveline reflected to the wheels
(:func:`rotating_mass`), the longitudinal balance of a truck in the body
frame is

.. math::

    (m + m_{rot})\\,\\dot v_x - m\\,v_y r_z
        = F_t - F_b - F_c - \\tfrac12 \\rho C_d A\\, v_x |v_x| - m g (f \\cos\\beta + \\sin\\beta),

    F_t = \\frac{T\\, i_g i_0 \\eta}{r_e}, \\qquad F_c = F_{y,f} \\sin\\delta,

and an accelerometer on the body x axis at the centre of mass reads the
specific force :math:`a_{sen} = \\dot v_x - v_y r_z + g \\sin\\beta`
(:func:`specific_force`).  The lateral terms come from the steady-state
single-track model: with the lateral acceleration :math:`a_y = v_x r_z`
the axle side forces are :math:`F_{y,f} = m a_y l_r / L`,
:math:`F_{y,r} = m a_y l_f / L` (:func:`axle_side_forces`), the rear slip
angle :math:`\\alpha_r = F_{y,r} / C_r` and the lateral speed at the centre
of mass :math:`v_y = l_r r_z - v_x \\alpha_r` (:func:`lateral_velocity`).

The truck plant (``runner.truck``), the sensor models and the estimators'
features (:mod:`estimators.features`) all compute these terms with the
functions below, so a term cannot mean one thing in the truth and another
in an estimator; what differs is only the parameters each side knows (the
truth its load-dependent ones, an estimator the nominal constants).

Units: SI throughout (N, kg, m, s, rad); every function broadcasts over numpy arrays.
"""

from __future__ import annotations

import numpy as np

#: Standard gravity, m/s².
GRAVITY = 9.80665


def tractive_force(torque_Nm, gear_ratio, final_drive, efficiency, wheel_radius_m):
    """Wheel tractive force of the engine torque, F_t = T·i_g·i_0·η / r_e, N."""
    return torque_Nm * gear_ratio * final_drive * efficiency / wheel_radius_m


def aero_drag(aero_coefficient, speed_mps):
    """Air drag against the motion, k·v|v| with k = ½·ρ·C_d·A (N·s²/m²), N."""
    return aero_coefficient * speed_mps * np.abs(speed_mps)


def rolling_resistance(mass_kg, rolling_coefficient, slope_rad):
    """Rolling resistance m·g·f·cos β, N."""
    return mass_kg * GRAVITY * rolling_coefficient * np.cos(slope_rad)


def grade_resistance(mass_kg, slope_rad):
    """Grade resistance m·g·sin β, N (positive uphill)."""
    return mass_kg * GRAVITY * np.sin(slope_rad)


def rotating_mass(gear_ratio, final_drive, efficiency, wheel_radius_m, engine_inertia_kgm2,
                  gearbox_inertia_kgm2, wheel_inertia_kgm2, engine_coupled=True):
    """Equivalent translational mass of the rotating parts, kg.

    .. math::

        m_{rot} = \\frac{J_w + c\\,(J_e + J_g)(i_g i_0)^2 \\eta}{r_e^2},

    with J_w the wheels, tyres, brake drums and axle shafts (all axles), J_e
    the engine with flywheel and clutch, J_g the gearbox input side, and
    c = 1 while the clutch is closed (``engine_coupled``), 0 while it is open
    (a gear shift, or the clutch slipping below idle speed).
    """
    overall = gear_ratio * final_drive
    engine = np.where(engine_coupled, (engine_inertia_kgm2 + gearbox_inertia_kgm2) * overall * overall * efficiency, 0.0)
    return (wheel_inertia_kgm2 + engine) / (wheel_radius_m * wheel_radius_m)


def axle_side_forces(mass_kg, lateral_accel_mps2, cog_to_front_m, wheelbase_m):
    """Steady-state axle side forces (F_y,f, F_y,r) = m·a_y·(l_r, l_f) / L, N (l_r = L − l_f)."""
    per_length = mass_kg * lateral_accel_mps2 / wheelbase_m
    return per_length * (wheelbase_m - cog_to_front_m), per_length * cog_to_front_m


def slip_angle(side_force_N, cornering_stiffness_Nprad):
    """Axle slip angle α = F_y / C, rad (0 where the side force is 0)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(side_force_N == 0.0, 0.0, side_force_N / cornering_stiffness_Nprad)


def lateral_velocity(yaw_rate_radps, speed_mps, cog_to_front_m, wheelbase_m, rear_slip_rad):
    """Lateral speed at the centre of mass, v_y = l_r·r_z − v_x·α_r, m/s (positive left)."""
    return (wheelbase_m - cog_to_front_m) * yaw_rate_radps - speed_mps * rear_slip_rad


def cornering_drag(front_side_force_N, steering_angle_rad):
    """Longitudinal drag of the front tyres' side force, F_c = F_y,f·sin δ, N."""
    return front_side_force_N * np.sin(steering_angle_rad)


def yaw_coupling(mass_kg, lateral_velocity_mps, yaw_rate_radps):
    """The body-frame term m·v_y·r_z of the longitudinal balance, N."""
    return mass_kg * lateral_velocity_mps * yaw_rate_radps


def specific_force(accel_mps2, lateral_velocity_mps, yaw_rate_radps, slope_rad):
    """What a body-x accelerometer at the centre of mass reads, a = v̇_x − v_y·r_z + g·sin β, m/s²."""
    return accel_mps2 - lateral_velocity_mps * yaw_rate_radps + GRAVITY * np.sin(slope_rad)


def longitudinal_acceleration(traction_N, brake_N, cornering_drag_N, aero_N, rolling_N, grade_N, yaw_coupling_N,
                              inertial_mass_kg):
    """v̇_x from the balance: (F_t − F_b − F_c − F_aero − F_roll − F_grade + m·v_y·r_z) / (m + m_rot), m/s²."""
    return (traction_N - brake_N - cornering_drag_N - aero_N - rolling_N - grade_N + yaw_coupling_N) / inertial_mass_kg
