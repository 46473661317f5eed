"""The run directory: the one owner of its names, column prefixes, records, schema version and readers.

Every writer (run, replay, batch, the recorder) and every reader goes through
these names; other packages import them from here, not from the submodules:

* :mod:`analysis.rundir.layout` — file and folder names, step-column prefixes
  and the functions that build and parse column names;
* :mod:`analysis.rundir.records` — ``experiment.json``, ``run.json``,
  ``manifest.json``, ``batch.json`` and the schema version;
* :mod:`analysis.rundir.steps` — the step chunks: their layout (sorted by
  truck, row groups of whole trucks), pruned reads and truck groups;
* :mod:`analysis.rundir.runs` — the truck table and the summary;
* :mod:`analysis.rundir.dataset` — a batch directory's pooled summary and
  parquet dataset.
"""

from analysis.rundir.dataset import (
    batch_dataset, batch_runs, complete_run_dirs, expand_run_dirs, is_batch_dir, link_dataset, pool_summaries,
    read_batch_steps, read_batch_summary,
)
from analysis.rundir.layout import (
    ALL_FAULTS, BATCH_FILE, CHECKPOINT_DIR, CHECKPOINT_LOOP_GLOB, CHECKPOINT_STATE_GLOB, CHUNK_GLOB, DATASET_DIR,
    DATASET_TABLES, EXPERIMENT_FILE, FAULT_PREFIX, KEY_COLUMNS, MANIFEST_FILE, POSITION_COLUMNS, REPLAY_PREFIX,
    RUN_COLUMN, RUN_FILE, SCENARIO_DIR, SENSOR_PREFIX, STEPS_DIR, SUMMARY_FILE, TRIP_COLUMN, TRUCKS_FILE, TRUE_PREFIX,
    UNIT_COLUMNS, VEHICLE_PREFIX, RecordedColumn, checkpoint_names, chunk_index, chunk_name, dataset_part_name,
    dataset_partition, estimate_column, estimate_variant, expand_faults, fault_column, fault_columns, parse_column,
    replay_dir_name, sensor_column, true_column, vehicle_column,
)
from analysis.rundir.records import (
    READ_VERSIONS, SCHEMA_VERSION, VERSION_KEY, CorruptFileError, SchemaVersionError, completed_hash, is_run_dir,
    read_batch_record, read_experiment, read_json, read_manifest, read_run_record, record_version, refuse_corrupt,
    remove_results, version_error, write_batch_record, write_experiment, write_manifest, write_run_record,
)
from analysis.rundir.runs import load_summary, read_trucks, write_chunk, write_summary, write_trucks
from analysis.rundir.steps import (
    MAX_ROWS_PER_GROUP, ROW_GROUP_ROWS, StepChunks, chunk_paths, partition_trucks, read_chunk, read_steps,
    step_columns, time_order, trip_ids, truck_groups, truck_row_counts,
)

__all__ = [
    "ALL_FAULTS",
    "BATCH_FILE",
    "CHECKPOINT_DIR",
    "CHECKPOINT_LOOP_GLOB",
    "CHECKPOINT_STATE_GLOB",
    "CHUNK_GLOB",
    "DATASET_DIR",
    "DATASET_TABLES",
    "EXPERIMENT_FILE",
    "FAULT_PREFIX",
    "KEY_COLUMNS",
    "MANIFEST_FILE",
    "MAX_ROWS_PER_GROUP",
    "POSITION_COLUMNS",
    "READ_VERSIONS",
    "REPLAY_PREFIX",
    "ROW_GROUP_ROWS",
    "RUN_COLUMN",
    "RUN_FILE",
    "SCENARIO_DIR",
    "SCHEMA_VERSION",
    "SENSOR_PREFIX",
    "STEPS_DIR",
    "SUMMARY_FILE",
    "TRIP_COLUMN",
    "TRUCKS_FILE",
    "TRUE_PREFIX",
    "UNIT_COLUMNS",
    "VEHICLE_PREFIX",
    "VERSION_KEY",
    "CorruptFileError",
    "RecordedColumn",
    "SchemaVersionError",
    "StepChunks",
    "batch_dataset",
    "batch_runs",
    "checkpoint_names",
    "chunk_index",
    "chunk_name",
    "chunk_paths",
    "complete_run_dirs",
    "completed_hash",
    "dataset_part_name",
    "dataset_partition",
    "estimate_column",
    "estimate_variant",
    "expand_faults",
    "expand_run_dirs",
    "fault_column",
    "fault_columns",
    "is_batch_dir",
    "is_run_dir",
    "link_dataset",
    "load_summary",
    "parse_column",
    "partition_trucks",
    "pool_summaries",
    "read_batch_record",
    "read_batch_steps",
    "read_batch_summary",
    "read_chunk",
    "read_experiment",
    "read_json",
    "read_manifest",
    "read_run_record",
    "read_steps",
    "read_trucks",
    "record_version",
    "refuse_corrupt",
    "remove_results",
    "replay_dir_name",
    "sensor_column",
    "step_columns",
    "time_order",
    "trip_ids",
    "truck_groups",
    "truck_row_counts",
    "true_column",
    "vehicle_column",
    "version_error",
    "write_batch_record",
    "write_chunk",
    "write_experiment",
    "write_manifest",
    "write_run_record",
    "write_summary",
    "write_trucks",
]
