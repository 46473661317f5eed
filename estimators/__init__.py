"""Mass and slope estimators batched over a fleet axis, and what they share: frame, interface, registry, bank.

:mod:`~estimators.bank`: many estimator variants stepped together over one fleet axis
:mod:`~estimators.base`: the batched estimator interface of every mass and slope estimator
:mod:`~estimators.exports`: lazy re-exports of a package's public names (PEP 562)
:mod:`~estimators.features`: frame-derived inputs, each computed at most once per step
:mod:`~estimators.frame`: the sensor frame and vehicle constants, the one contract with the estimators
:mod:`~estimators.plugins`: estimator kinds from outside the package: import paths and entry points
:mod:`~estimators.presets`: named hyperparameter sets of the estimator kinds
:mod:`~estimators.registry`: estimator kinds -> (class, paper-default hyperparameters)
:mod:`~estimators.synthetic`: synthetic sensor logs with known truth, without SUMO
:mod:`~estimators.testing`: the conformance kit, ``check_estimator(MyEstimator)``
:mod:`~estimators.vehicle_dynamics`: the body-frame longitudinal balance terms, shared by plant, sensors, estimators
"""

from estimators.exports import lazy_exports

__all__ = [
    "CHECKS", "ENTRY_POINT_GROUP", "FLAGS", "FLAG_OUTPUTS", "GRAVITY", "MAP_AIDED", "MAP_SIGNALS", "OPTIONAL_SIGNALS",
    "PRESETS", "REGISTRY", "REQUIRED", "SIGNALS", "SLOPE_FILTER_KINDS", "TORQUE_BALANCE_SIGNALS", "TRUE_MASS",
    "TUNED_IMM", "TUNED_SLOPE", "VARIANT_KEYS", "VEHICLE_FIELDS", "WITHHELD_OUTPUTS", "Estimator", "EstimatorBank",
    "EstimatorCheckError", "Frame", "FrameFeatures", "Kind", "PluginError", "SyntheticLog", "VariantSpec",
    "VehicleParams", "aero_drag",
    "all_finite", "axle_side_forces", "check_estimator", "cornering_drag", "coupled_log", "create", "default_variants",
    "estimator_class", "grade_resistance", "installed_kind_names", "is_import_path", "lateral_velocity", "lazy_exports",
    "longitudinal_acceleration", "paper_truck", "plugin_dirs", "preset_params", "preset_variants", "presets_of",
    "remember_wheel_speed", "require", "require_pair", "resolve", "rolling_resistance", "rotating_mass", "slip_angle",
    "specific_force", "supported_quantities", "synthesize", "use_plugin_dirs", "validate_variants",
    "wheel_speed_measurement_noise", "yaw_coupling",
]

__getattr__, __dir__ = lazy_exports(__name__, __all__, {
    "estimators.bank": (
        "TRUE_MASS", "VARIANT_KEYS", "EstimatorBank", "VariantSpec", "default_variants", "preset_variants",
        "validate_variants",
    ),
    "estimators.base": (
        "FLAG_OUTPUTS", "TORQUE_BALANCE_SIGNALS", "WITHHELD_OUTPUTS", "Estimator", "all_finite", "require",
        "require_pair", "supported_quantities",
    ),
    "estimators.features": ("FrameFeatures", "remember_wheel_speed"),
    "estimators.frame": (
        "FLAGS", "MAP_SIGNALS", "OPTIONAL_SIGNALS", "SIGNALS", "VEHICLE_FIELDS", "Frame", "VehicleParams",
    ),
    "estimators.plugins": ("ENTRY_POINT_GROUP", "PluginError", "is_import_path", "plugin_dirs", "use_plugin_dirs"),
    "estimators.presets": (
        "PRESETS", "SLOPE_FILTER_KINDS", "TUNED_IMM", "TUNED_SLOPE", "preset_params", "presets_of",
        "wheel_speed_measurement_noise",
    ),
    "estimators.registry": (
        "MAP_AIDED", "REGISTRY", "REQUIRED", "Kind", "create", "estimator_class", "installed_kind_names", "resolve",
    ),
    "estimators.synthetic": ("SyntheticLog", "coupled_log", "paper_truck", "synthesize"),
    "estimators.testing": ("CHECKS", "EstimatorCheckError", "check_estimator"),
    "estimators.vehicle_dynamics": (
        "GRAVITY", "aero_drag", "axle_side_forces", "cornering_drag", "grade_resistance", "lateral_velocity",
        "longitudinal_acceleration", "rolling_resistance", "rotating_mass", "slip_angle", "specific_force",
        "yaw_coupling",
    ),
})
