"""Joint estimators of mass, slope and accelerometer offset from the torque balance and the accelerometer.

:mod:`~estimators.joint.law` (the state's process and measurement laws per step),
:mod:`~estimators.joint.ekf` (the batched EKF),
:mod:`~estimators.joint.calibration` (the EKF with a torque gain calibrated over a truck's trips).
"""

from estimators.joint.calibration import CalibratedJointEKF
from estimators.joint.ekf import JointEKF
from estimators.joint.law import MASS_SCALE_KG, JointLaw, Mode

__all__ = ["MASS_SCALE_KG", "CalibratedJointEKF", "JointEKF", "JointLaw", "Mode"]
