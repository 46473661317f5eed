"""analysis.rundir's names and records: column names round-trip, versions are read, migrated or refused."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pandas as pd
import pytest

from analysis import rundir
from analysis.rundir import (
    ALL_FAULTS, BATCH_FILE, MANIFEST_FILE, READ_VERSIONS, RUN_COLUMN, SCHEMA_VERSION, VERSION_KEY, SchemaVersionError,
    batch_runs, estimate_column, estimate_variant, expand_faults, fault_column, fault_columns, parse_column,
    read_experiment, read_manifest, read_run_record, sensor_column, true_column, vehicle_column, write_batch_record,
    write_experiment, write_manifest, write_run_record,
)

README = Path(__file__).resolve().parents[2] / "README.md"


def test_every_column_name_parses_back_to_what_built_it():
    built = {
        true_column("mass_kg"): ("true", "mass_kg", None),
        sensor_column("accel_long_mps2"): ("sensor", "accel_long_mps2", None),
        fault_column("burst:accel_long_mps2"): ("fault", "burst:accel_long_mps2", None),
        estimate_column("imm_ckf", "slope_rad"): ("estimate", "slope_rad", "imm_ckf"),
        estimate_column("tuned.v2", "mass_kg"): ("estimate", "mass_kg", "tuned.v2"),  # a dotted variant name
        "t_s": ("key", "t_s", None),
        "lane_pos_m": ("position", "lane_pos_m", None),
        "odometer": ("other", "odometer", None),
    }
    assert list(built)[:4] == ["true.mass_kg", "sensor.accel_long_mps2", "fault.burst:accel_long_mps2",
                               "imm_ckf.slope_rad"]  # the names the README documents
    for column, (kind, name, variant) in built.items():
        parsed = parse_column(column)
        assert (parsed.kind, parsed.name, parsed.variant) == (kind, name, variant), column
        assert estimate_variant(column) == variant
    assert vehicle_column("mass_kg") == "vehicle.mass_kg"


def test_a_variant_named_like_a_prefix_is_refused_and_fault_wildcards_expand():
    for reserved in ("true", "sensor", "fault"):
        with pytest.raises(ValueError, match=f"estimator variant name '{reserved}' is reserved"):
            estimate_column(reserved, "mass_kg")
    recorded = ["t_s", "fault.a", "true.brake", "fault.b"]
    assert fault_columns(recorded) == ["fault.a", "fault.b"]
    assert expand_faults(["t_s", ALL_FAULTS, "true.brake"], recorded) == ["t_s", "fault.a", "fault.b", "true.brake"]
    assert expand_faults(["t_s"], recorded) == ["t_s"]


def test_every_name_of_the_layout_is_in_the_readme_run_directory_section():
    text = README.read_text()
    section = text[text.index("## The run directory"):]
    section = section[:section.index("\n## ", 1)]
    names = [rundir.EXPERIMENT_FILE, rundir.RUN_FILE, rundir.MANIFEST_FILE, rundir.TRUCKS_FILE, rundir.SUMMARY_FILE,
             f"{rundir.STEPS_DIR}/part-NNNNN.parquet", f"{rundir.SCENARIO_DIR}/", f"{rundir.CHECKPOINT_DIR}/",
             rundir.REPLAY_PREFIX, VERSION_KEY]
    assert [name for name in names if name not in section] == []
    assert rundir.chunk_name(12) == "part-00012.parquet" and rundir.checkpoint_names(3) == ("sumo-00003.xml",
                                                                                            "loop-00003.pkl")


def test_records_carry_this_codes_version_and_a_version_1_record_is_migrated_on_read(tmp_path):
    write_run_record(tmp_path, {"status": "complete"})
    on_disk = json.loads((tmp_path / rundir.RUN_FILE).read_text())
    assert on_disk == {"status": "complete", VERSION_KEY: SCHEMA_VERSION} and SCHEMA_VERSION == 2
    write_experiment(tmp_path, {"run_id": "old", VERSION_KEY: 2}, schema_version=1)
    assert VERSION_KEY not in json.loads((tmp_path / rundir.EXPERIMENT_FILE).read_text())  # as written before versions
    assert read_experiment(tmp_path) == {"run_id": "old", VERSION_KEY: SCHEMA_VERSION}
    assert READ_VERSIONS == (1, 2)


@pytest.mark.parametrize("version", [0, 3])
def test_a_record_of_an_unknown_version_is_refused_in_one_line_naming_both_versions(tmp_path, version):
    write_manifest(tmp_path, "complete", [], 0, None, 1, 0.1, schema_version=version)
    write_run_record(tmp_path, {"status": "complete"}, schema_version=version)
    for read, name in ((read_manifest, MANIFEST_FILE), (read_run_record, rundir.RUN_FILE)):
        with pytest.raises(SchemaVersionError) as refused:
            read(tmp_path)
        assert str(refused.value) == (f"{tmp_path / name}: run-directory schema version {version}; "
                                      "this massgrade reads versions 1-2")
        assert isinstance(refused.value, ValueError)  # the CLI's bad input: exit 2
    write_batch_record(tmp_path, [{RUN_COLUMN: "a", "status": "complete"}], schema_version=version)
    with pytest.raises(SchemaVersionError, match=re.escape(f"{tmp_path / BATCH_FILE}: batch-directory schema "
                                                           f"version {version}; this massgrade reads versions 1-2")):
        batch_runs(tmp_path)
    write_batch_record(tmp_path, [{RUN_COLUMN: "a", "status": "complete"}], schema_version=1)
    pd.testing.assert_frame_equal(batch_runs(tmp_path), pd.DataFrame({RUN_COLUMN: ["a"], "status": ["complete"]}))
