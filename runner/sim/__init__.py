"""The simulation loop: SUMO I/O, fleet slots, the per-step pipeline, its record, the recorder, checkpoints.

:mod:`~runner.sim.checkpoints`: SUMO's saved state and the pickled loop, to resume a stopped run
:mod:`~runner.sim.grade_lookup`: the grade map under each truck, looked up every step
:mod:`~runner.sim.loop`: the fleet loop: SUMO → plant → sensors → faults → estimators → recorder
:mod:`~runner.sim.recorder`: chunked parquet recording, one row per truck and recorded step
:mod:`~runner.sim.slots`: fixed-capacity slots for the trucks on the road
:mod:`~runner.sim.step_record`: the columns of the step record and their values at one step
:mod:`~runner.sim.sumo_io`: everything said to and heard from SUMO, through libsumo
"""

from estimators.exports import lazy_exports

__all__ = [
    "CHECKPOINT_VERSION", "HEADER", "LATERAL_TRUTH", "PLANT_TRUTH", "ChunkedRecorder", "FleetFullError", "FleetLoop",
    "FleetReader", "GradeMapLookup", "LoopOutcome", "SlotTable", "checkpoint_version", "close_simulation",
    "latest_checkpoint", "load_checkpoint", "only_active", "simulate", "start_simulation",
]

__getattr__, __dir__ = lazy_exports(__name__, __all__, {
    "runner.sim.checkpoints": (
        "CHECKPOINT_VERSION", "HEADER", "checkpoint_version", "latest_checkpoint", "load_checkpoint",
    ),
    "runner.sim.grade_lookup": ("GradeMapLookup",),
    "runner.sim.loop": ("FleetLoop", "LoopOutcome", "simulate"),
    "runner.sim.recorder": ("ChunkedRecorder",),
    "runner.sim.slots": ("FleetFullError", "SlotTable", "only_active"),
    "runner.sim.step_record": ("LATERAL_TRUTH", "PLANT_TRUTH"),
    "runner.sim.sumo_io": ("FleetReader", "close_simulation", "start_simulation"),
})
