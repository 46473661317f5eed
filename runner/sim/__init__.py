"""The simulation loop: SUMO I/O, fleet slots, the per-step pipeline, its record, the recorder, checkpoints."""
