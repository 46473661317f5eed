"""Lateral truth from SUMO's heading: a steady-state single-track (bicycle) model.

SUMO moves vehicles along lanes and reports only the heading.  The yaw rate
is its rate of change,

.. math::

    \\psi = \\tfrac{\\pi}{2} - \\operatorname{rad}(\\text{angle}_{SUMO}), \\qquad
    r_z = \\operatorname{wrap}_{(-\\pi, \\pi]}(\\psi_k - \\psi_{k-1}) / \\Delta t,

(SUMO's angle is degrees clockwise from north; :math:`\\psi` is
counter-clockwise from east, so :math:`r_z > 0` turns left).  The first step
of a new truck has no previous heading and reports :math:`r_z = 0`.

The single-track model in steady state (:math:`\\dot r = 0`,
:math:`a_y = v_x r_z`, small angles) with the centre of mass a distance
:math:`l_f` behind the front axle and :math:`l_r = L - l_f` ahead of the rear
axle gives

.. math::

    F_{yf} = m a_y \\frac{l_r}{L}, \\quad F_{yr} = m a_y \\frac{l_f}{L}, \\quad
    \\alpha_{f,r} = \\frac{F_{yf,r}}{C_{f,r}},

    v_y = l_r r_z - v_x \\alpha_r, \\qquad
    \\delta = \\frac{L r_z}{v_x} + \\alpha_f - \\alpha_r.

The parameters follow the load: :math:`l_f` is interpolated between the
truck class's empty and fully loaded values, the axle loads include the
longitudinal load transfer :math:`\\mp m a_x h / L`, and the axle cornering
stiffness is degressive in the axle load,

.. math::

    C = k\\, F_{z,0} \\left(\\frac{F_z}{F_{z,0}}\\right)^{e},

with :math:`k` the class's ``cornering_coefficient``, :math:`F_{z,0}` the
static axle load of the empty truck and :math:`e` the
``cornering_load_exponent`` (1 would make the truck neutral-steering at any
load; real tyres have :math:`e < 1`, so a load shifted rearwards adds
understeer).  The cornering drag :math:`F_{yf} \\sin\\delta` is what turning
costs longitudinally.  Every term is computed by
:mod:`estimators.vehicle_dynamics`, the functions the truck plant, the
sensors and the estimators' features share.  :meth:`LateralModel.state` is
a pure function of speed, yaw rate and acceleration: the truck plant
evaluates it at the speed it solves for (:mod:`runner.truck.plant`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from estimators.vehicle_dynamics import (GRAVITY, axle_side_forces, cornering_drag, lateral_velocity,
                                         slip_angle)
from runner.sim.slots import only_active
from sumo_net.trucks import TruckClass


def heading_from_sumo_angle(angle_deg: np.ndarray) -> np.ndarray:
    """Heading ψ, rad counter-clockwise from east, from SUMO's degrees clockwise from north."""
    return np.pi / 2.0 - np.radians(angle_deg)


@dataclass
class LateralState:
    """Lateral truth after one step, arrays of shape (N,), NaN in inactive slots.

    Attributes
    ----------
    yaw_rate_radps : r_z, positive counter-clockwise.
    lateral_accel_mps2 : a_y = v_x·r_z.
    steering_angle_rad : front road-wheel angle δ, positive left.
    lateral_velocity_mps : v_y at the centre of mass, positive left.
    front_lateral_force_N, rear_lateral_force_N : F_yf, F_yr (sum over each axle).
    front_axle_load_N, rear_axle_load_N : F_zf, F_zr with longitudinal load transfer.
    cornering_drag_N : F_yf·sin δ.
    """

    yaw_rate_radps: np.ndarray
    lateral_accel_mps2: np.ndarray
    steering_angle_rad: np.ndarray
    lateral_velocity_mps: np.ndarray
    front_lateral_force_N: np.ndarray
    rear_lateral_force_N: np.ndarray
    front_axle_load_N: np.ndarray
    rear_axle_load_N: np.ndarray
    cornering_drag_N: np.ndarray


class LateralModel:
    """Batched steady-state single-track model.

    Parameters
    ----------
    n_slots : int
        Capacity N of the fleet axis.
    cornering_load_exponent : float
        Exponent e of the degressive cornering stiffness C ∝ F_z^e, in (0, 1].
    max_steer_rad : float
        Largest road-wheel angle; δ is clipped to ±max_steer_rad (crawling
        through a junction, where L·r_z/v_x grows without bound).
    min_speed_mps : float
        Speed below which the kinematic term uses this speed instead.

    Attributes
    ----------
    heading_rad_ : ndarray (N,)
        Heading at the previous step (NaN right after assign).
    """

    def __init__(self, n_slots: int, cornering_load_exponent: float = 0.8, max_steer_rad: float = 0.7,
                 min_speed_mps: float = 0.5):
        if not 0.0 < cornering_load_exponent <= 1.0:
            raise ValueError(f"LateralModel: cornering_load_exponent must be in (0, 1], got {cornering_load_exponent}")
        self.n_slots = n_slots
        self.cornering_load_exponent = cornering_load_exponent
        self.max_steer_rad = max_steer_rad
        self.min_speed_mps = min_speed_mps
        nan = lambda: np.full(n_slots, np.nan)  # noqa: E731
        self.heading_rad_ = nan()
        self._mass = nan()
        self._wheelbase = nan()
        self._cog_front = nan()   # l_f
        self._cog_height = nan()
        self._stiff_front = nan()  # k·F_z0 of the front axle
        self._stiff_rear = nan()
        self._load_front0 = nan()  # F_z0
        self._load_rear0 = nan()

    def assign(self, slots: np.ndarray, trucks: list[TruckClass], load_kg: np.ndarray) -> None:
        """Parameters of new trucks in ``slots``; their first step reports zero yaw rate."""
        slots = np.asarray(slots, dtype=np.int64)
        load_kg = np.broadcast_to(np.asarray(load_kg, dtype=float), slots.shape)
        if len(trucks) != slots.size:
            raise ValueError(f"LateralModel.assign: {len(trucks)} trucks for {slots.size} slots")
        for slot, truck, load in zip(slots, trucks, load_kg):
            share = 0.0 if truck.max_payload_kg <= 0 else min(float(load) / truck.max_payload_kg, 1.0)
            l_f = truck.cog_to_front_empty_m + share * (truck.cog_to_front_full_m - truck.cog_to_front_empty_m)
            empty_weight = truck.curb_mass_kg * GRAVITY
            l_f0 = truck.cog_to_front_empty_m
            self._mass[slot] = truck.mass_kg(float(load))
            self._wheelbase[slot] = truck.wheelbase_m
            self._cog_front[slot] = l_f
            self._cog_height[slot] = truck.cog_height_m
            self._load_front0[slot] = empty_weight * (truck.wheelbase_m - l_f0) / truck.wheelbase_m
            self._load_rear0[slot] = empty_weight * l_f0 / truck.wheelbase_m
            self._stiff_front[slot] = truck.cornering_coefficient * self._load_front0[slot]
            self._stiff_rear[slot] = truck.cornering_coefficient * self._load_rear0[slot]
        self.heading_rad_[slots] = np.nan

    def yaw_rate(self, dt: float, active: np.ndarray, sumo_angle_deg: np.ndarray) -> np.ndarray:
        """Yaw rate r_z over the step from the change of SUMO's heading (0 on a new truck's first step), rad/s.

        Remembers the heading of the active slots for the next step.
        """
        heading = heading_from_sumo_angle(sumo_angle_deg)
        turn = np.remainder(heading - self.heading_rad_ + np.pi, 2.0 * np.pi) - np.pi
        np.copyto(self.heading_rad_, heading, where=active)
        return np.where(np.isnan(turn), 0.0, turn / dt)

    def state(self, active: np.ndarray, speed_mps: np.ndarray, yaw_rate_radps: np.ndarray,
              accel_mps2: np.ndarray) -> LateralState:
        """Steady-state single-track state of every active slot at speed ``speed_mps``.

        A pure function of its inputs and the assigned parameters (the truck
        plant evaluates it at the speed it is solving for).

        Parameters
        ----------
        active : ndarray of bool, shape (N,)
        speed_mps : ndarray, shape (N,)
            Longitudinal speed v_x.
        yaw_rate_radps : ndarray, shape (N,)
            r_z (:meth:`yaw_rate`).
        accel_mps2 : ndarray, shape (N,)
            Longitudinal acceleration v̇_x (load transfer).

        Returns
        -------
        LateralState
        """
        mass, wheelbase, l_f = self._mass, self._wheelbase, self._cog_front
        weight = mass * GRAVITY
        transfer = mass * accel_mps2 * self._cog_height / wheelbase
        load_front = np.maximum(weight * (wheelbase - l_f) / wheelbase - transfer, 0.0)
        load_rear = np.maximum(weight * l_f / wheelbase + transfer, 0.0)
        e = self.cornering_load_exponent
        stiff_front = self._stiff_front * (load_front / self._load_front0) ** e
        stiff_rear = self._stiff_rear * (load_rear / self._load_rear0) ** e

        lat_accel = speed_mps * yaw_rate_radps
        force_front, force_rear = axle_side_forces(mass, lat_accel, l_f, wheelbase)
        slip_front = slip_angle(force_front, stiff_front)
        slip_rear = slip_angle(force_rear, stiff_rear)
        v_y = lateral_velocity(yaw_rate_radps, speed_mps, l_f, wheelbase, slip_rear)
        steer = wheelbase * yaw_rate_radps / np.maximum(speed_mps, self.min_speed_mps) + slip_front - slip_rear
        steer = np.clip(steer, -self.max_steer_rad, self.max_steer_rad)

        return LateralState(
            yaw_rate_radps=only_active(active, yaw_rate_radps),
            lateral_accel_mps2=only_active(active, lat_accel),
            steering_angle_rad=only_active(active, steer),
            lateral_velocity_mps=only_active(active, v_y),
            front_lateral_force_N=only_active(active, force_front),
            rear_lateral_force_N=only_active(active, force_rear),
            front_axle_load_N=only_active(active, load_front),
            rear_axle_load_N=only_active(active, load_rear),
            cornering_drag_N=only_active(active, cornering_drag(force_front, steer)),
        )
