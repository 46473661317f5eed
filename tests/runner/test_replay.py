"""massgrade replay: the run's own variants reproduce the recording bit for bit; new variants equal a live run."""

import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from analysis.compare.compare import read_summary
from analysis.rundir import (
    REPLAY_PREFIX, RUN_FILE, SUMMARY_FILE, chunk_index, chunk_paths, estimate_variant, load_summary, parse_column,
    read_experiment, read_manifest, read_run_record, read_steps, write_chunk, write_experiment,
)
from estimators.bank import VariantSpec
from estimators.kernels import using
from runner.cli.main import EXIT_BAD_INPUT, main
from runner.experiment.estimators_file import read_estimators
from runner.experiment.schema import ExperimentError, parse_experiment
from runner.logs.frames import LogError
from runner.execute.replay import checked_variants, default_out_dir, replay_run
from runner.execute.run import run_experiment
from small_runs import estimator_tables

#: The recorded run's variants, each named after its kind.
OWN_KINDS = ("mffrls", "imm_ckf", "ckf_kinematic")
OWN = estimator_tables(*OWN_KINDS)
#: New parameters: another Huber threshold, a slope filter fed by it, another Markov chain.
NEW = """
[[estimators]]
name = "mffrls_c500"
kind = "mffrls"
params = { huber_c = 500.0, forgetting = 0.999 }

[[estimators]]
name = "imm_sticky"
kind = "imm_ckf"
params = { transition = [[0.995, 0.005], [0.005, 0.995]] }
mass_source = "mffrls_c500"

[[estimators]]
name = "ckf_kinematic"
kind = "ckf_kinematic"
"""


def _experiment(estimators_toml: str, tmp: Path, sensors: str = "standard"):
    path = tmp / "est.toml"
    path.write_text(estimators_toml)
    doc = {"name": "replay", "seed": 3, "run": {"duration_s": 40.0, "rows_per_chunk": 100},
           "fleet": {"n_trucks": 4}, "faults": "paper", "scoring": {"warmup_s": 10.0}, "sensors": {"preset": sensors},
           "estimators": [{k: v for k, v in vars(s).items()} for s in read_estimators(path)]}
    return parse_experiment(doc, "replay.toml", Path.cwd())


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """The same tiny SUMO run twice: with the OWN variants and with the NEW ones."""
    tmp = tmp_path_factory.mktemp("replay")
    out = {}
    for name, text in (("own", OWN), ("new", NEW)):
        (tmp / name).mkdir()
        run_experiment(_experiment(text, tmp / name), tmp / name / "run", progress=False)
        out[name] = tmp / name / "run"
    (tmp / "new.toml").write_text(NEW)
    out["new_toml"] = tmp / "new.toml"
    return out


def _estimate_columns(run_dir: Path) -> list[str]:
    names = {v["name"] for v in read_experiment(run_dir)["estimators"]}
    return [c for c in pq.read_schema(chunk_paths(run_dir)[0]).names if estimate_variant(c) in names]


@pytest.mark.sumo
def test_the_two_live_runs_saw_the_same_sensor_frames(runs):
    recorded = pq.read_schema(chunk_paths(runs["own"])[0]).names
    columns = [c for c in recorded if parse_column(c).kind in ("sensor", "true")]
    pd.testing.assert_frame_equal(read_steps(runs["own"], columns), read_steps(runs["new"], columns))


@pytest.mark.sumo
@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_own_variants_replay_bit_identically_into_a_run_shaped_directory(runs, tmp_path, backend):
    with using(backend):  # the recording was made on the default path
        outcome = replay_run(runs["own"], out_dir=tmp_path / "r")
    assert outcome.checked == ["mffrls", "imm_ckf", "ckf_kinematic"] and outcome.differing == []
    assert len(chunk_paths(runs["own"])) > 5  # streamed over many chunks: the bank state carries across them
    assert [p.name for p in chunk_paths(tmp_path / "r")] == [p.name for p in chunk_paths(runs["own"])]
    recorded, replayed = read_steps(runs["own"]), read_steps(tmp_path / "r")
    pd.testing.assert_frame_equal(replayed, recorded)  # every column: copied truth and sensors, replayed estimates
    summary = load_summary(tmp_path / "r")
    expected = load_summary(runs["own"])
    pd.testing.assert_frame_equal(summary.drop(columns="run_id"), expected.drop(columns="run_id"))
    run_json = read_run_record(tmp_path / "r")
    assert run_json["replay"]["truck_steps"] == len(recorded) and run_json["status"] == "complete"
    assert read_manifest(tmp_path / "r")["status"] == "complete"
    assert summary["run_id"].iloc[0].startswith(read_experiment(runs["own"])["run_id"] + "-replay-")


@pytest.mark.sumo
def test_new_parameters_replayed_equal_a_live_run_with_them(runs, tmp_path):
    variants = read_estimators(runs["new_toml"])
    outcome = replay_run(runs["own"], variants, tmp_path / "r")
    assert outcome.checked == ["ckf_kinematic"] and outcome.differing == []  # the one variant as recorded
    replayed, live = read_steps(tmp_path / "r"), read_steps(runs["new"])
    columns = _estimate_columns(runs["new"])
    assert set(columns) == set(_estimate_columns(tmp_path / "r"))
    pd.testing.assert_frame_equal(replayed[columns], live[columns])  # bit-identical to the fresh live run
    own = read_steps(runs["own"])
    assert not np.allclose(replayed["mffrls_c500.mass_kg"], own["mffrls.mass_kg"], equal_nan=True)
    assert not np.allclose(replayed["imm_sticky.slope_rad"], own["imm_ckf.slope_rad"], equal_nan=True)
    np.testing.assert_array_equal(replayed["ckf_kinematic.slope_rad"], own["ckf_kinematic.slope_rad"])
    pd.testing.assert_frame_equal(load_summary(tmp_path / "r").drop(columns="run_id"),
                                  load_summary(runs["new"]).drop(columns="run_id"))


def test_checked_variants_follow_the_mass_source():
    mass, slope = VariantSpec("m", "mffrls"), VariantSpec("s", "imm_ckf", mass_source="m")
    other_mass = VariantSpec("m", "mffrls", {"huber_c": 1.0})
    assert checked_variants([mass, slope], [mass, slope]) == ["m", "s"]
    assert checked_variants([other_mass, slope], [mass, slope]) == []  # s is fed by a different m
    assert checked_variants([VariantSpec("k", "ckf_kinematic")], [VariantSpec("k", "ckf_kinematic")]) == ["k"]


@pytest.mark.sumo
def test_cli_replay_prints_speed_and_identity_and_analysis_reads_the_result(runs, tmp_path, capsys):
    out = tmp_path / "r"
    assert main(["replay", str(runs["own"]), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "truck-steps/s" in text and "bit-identical to the recording" in text and "imm_ckf" in text
    assert main(["summary", str(out)]) == 0
    assert "ckf_kinematic" in capsys.readouterr().out
    assert main(["compare", str(out), "--estimators", "imm_ckf", "ckf_kinematic"]) == 0
    assert "4 trucks" in capsys.readouterr().out
    assert main(["map", str(out), "--estimators", "imm_ckf", "--out", str(tmp_path / "maps")]) == 0, \
        capsys.readouterr().err
    assert (tmp_path / "maps" / "edges.csv").is_file() and (tmp_path / "maps" / "along_rolling.png").is_file()


@pytest.mark.sumo
def test_cli_replay_default_out_dir_is_inside_the_run(runs, tmp_path, capsys):
    run_dir = tmp_path / "run"
    shutil.copytree(runs["own"], run_dir)
    assert main(["replay", str(run_dir), "--estimators", str(runs["new_toml"])]) == 0
    out = default_out_dir(run_dir, read_estimators(runs["new_toml"]))
    assert out.parent == run_dir and out.name.startswith(REPLAY_PREFIX) and (out / SUMMARY_FILE).is_file()
    assert str(out) in capsys.readouterr().out


@pytest.mark.sumo
def test_a_recording_that_differs_exits_1_naming_the_column(runs, tmp_path, capsys):
    run_dir = tmp_path / "run"
    shutil.copytree(runs["own"], run_dir)
    part = chunk_paths(run_dir)[2]
    table = pq.read_table(part).to_pandas()
    table.loc[table.index[1], "imm_ckf.slope_rad"] += 1e-12
    write_chunk(run_dir, chunk_index(part.name), pa.Table.from_pandas(table, preserve_index=False))
    assert main(["replay", str(run_dir), "--out", str(tmp_path / "r")]) == 1
    assert "1 column(s) differ from the recording: imm_ckf.slope_rad" in capsys.readouterr().out


@pytest.mark.sumo
def test_an_output_the_recording_lacks_counts_as_differing_not_as_a_crash(runs, tmp_path, capsys):
    run_dir = tmp_path / "run"  # as recorded by code older than the estimator's newest output
    shutil.copytree(runs["own"], run_dir)
    for part in chunk_paths(run_dir):
        write_chunk(run_dir, chunk_index(part.name), pq.read_table(part).drop_columns(["imm_ckf.reset"]))
    assert main(["replay", str(run_dir), "--out", str(tmp_path / "r")]) == 1
    assert "1 column(s) differ from the recording: imm_ckf.reset" in capsys.readouterr().out


@pytest.mark.sumo
def test_decimated_run_and_bad_out_dir_and_bad_estimators_file_are_refused(runs, tmp_path, capsys):
    run_dir = tmp_path / "run"
    shutil.copytree(runs["own"], run_dir)
    with pytest.raises(LogError, match="is the run directory being replayed"):
        replay_run(run_dir, out_dir=run_dir)
    meta = read_experiment(run_dir)
    meta["run"]["record_every"] = 5
    write_experiment(run_dir, meta)
    assert main(["replay", str(run_dir), "--out", str(tmp_path / "r")]) == EXIT_BAD_INPUT
    assert "record_every = 5" in capsys.readouterr().err
    bad = tmp_path / "bad.toml"
    bad.write_text('[[estimators]]\nname = "x"\nkind = "mffrls"\nparams = { huber = 3 }\n')
    with pytest.raises(ExperimentError, match=r"bad\.toml: \[\[estimators\]\] #1 \('x'\).*huber"):
        read_estimators(bad)
    bad.write_text('name = "no_estimators"\n')
    with pytest.raises(ExperimentError, match=r"bad\.toml: no \[\[estimators\]\] tables"):
        read_estimators(bad)


@pytest.mark.sumo
def test_a_replay_stopped_half_way_leaves_no_earlier_replays_results(runs, tmp_path, monkeypatch):
    out = tmp_path / "replay"
    replay_run(runs["own"], None, out)
    assert (out / SUMMARY_FILE).is_file() and read_run_record(out)["status"] == "complete"

    def stop(*args, **kwargs):
        raise KeyboardInterrupt  # the replay is stopped in its first chunk

    monkeypatch.setattr("runner.execute.replay.FrameStepper.step_rows", stop)
    with pytest.raises(KeyboardInterrupt):
        replay_run(runs["own"], read_estimators(runs["new_toml"]), out)
    assert not (out / SUMMARY_FILE).exists() and not (out / RUN_FILE).exists()
    assert read_manifest(out)["status"] == "running"
    with pytest.raises(FileNotFoundError, match=SUMMARY_FILE):
        read_summary(out)  # what compare and report read


@pytest.mark.sumo
def test_a_can_only_run_records_nan_for_what_its_signals_do_not_support_and_replays_it(tmp_path):
    """No accelerometer: the regression's mass and the kinematic filter's slope are NaN, live and in replay;
    rls_mf, which needs only the CAN signals, estimates both."""
    experiment = _experiment(estimator_tables(*OWN_KINDS, "rls_mf"), tmp_path, "can_only")
    run_experiment(experiment, tmp_path / "run", progress=False)
    steps = read_steps(tmp_path / "run")
    active = steps["sensor.wheel_speed_mps"].notna()
    assert active.sum() > 100
    for column in ("mffrls.mass_kg", "mffrls.mass_var_kg2", "imm_ckf.slope_rad", "ckf_kinematic.slope_rad"):
        assert steps[column].isna().all(), column
    assert steps.loc[active, "rls_mf.mass_kg"].notna().all() and steps.loc[active, "rls_mf.slope_rad"].notna().any()
    summary = load_summary(tmp_path / "run")  # scored samples have a finite estimate: none for ckf_kinematic
    assert set(summary["estimator"]) == {"rls_mf"} and summary["rmse"].notna().all()
    outcome = replay_run(tmp_path / "run", out_dir=tmp_path / "replayed")
    assert outcome.differing == [] and len(outcome.checked) == 4
