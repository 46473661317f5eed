"""``massgrade``: bad input exits 2 naming file, key and value; a stopped run leaves readable chunks.

The signal tests run ``python -m runner.cli.main run`` in a subprocess on a small
fleet with tiny chunks (a chunk every ten steps), wait for the first chunk
in ``manifest.json`` and then kill (SIGKILL) or stop (SIGINT, SIGTERM) it.
"""

from __future__ import annotations

import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from analysis.rundir import (
    CHUNK_GLOB, MANIFEST_FILE, STEPS_DIR, SUMMARY_FILE, chunk_paths, read_manifest, read_run_record, read_steps,
)
from runner.cli.main import EXIT_BAD_INPUT, EXIT_INTERRUPTED, main
from runner.sim.sumo_io import start_simulation

STEP_S = 0.1
#: The chunk names the README promises users (written by analysis.rundir.chunk_name).
CHUNK_NAME = re.compile(r"part-\d{5}\.parquet")

LONG_RUN = f"""
name = "stoppable"
seed = 5
faults = "paper"
[run]
duration_s = 3000.0
step_s = {STEP_S}
rows_per_chunk = 40
[fleet]
n_trucks = 4
"""

SHORT_RUN = """
name = "short"
seed = 2
[run]
duration_s = 30.0
[fleet]
n_trucks = 2
[scoring]
warmup_s = 5.0
converged_window_s = 5.0
"""


def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def _start_run(tmp_path: Path) -> tuple[subprocess.Popen, Path]:
    experiment = _write(tmp_path / "exp.toml", LONG_RUN)
    out = tmp_path / "run"
    process = subprocess.Popen(
        [sys.executable, "-m", "runner.cli.main", "run", str(experiment), "--out", str(out), "--quiet"],
        cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    return process, out


def _wait_for_chunks(process: subprocess.Popen, out: Path, n_chunks: int, timeout_s: float = 90.0) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        assert process.poll() is None, f"run ended early: {process.communicate()}"
        try:
            if len(read_manifest(out)["chunks"]) >= n_chunks:
                return
        except FileNotFoundError:
            pass
        time.sleep(0.05)
    process.kill()
    pytest.fail(f"no {n_chunks} chunks in {out / MANIFEST_FILE} after {timeout_s} s")


def _assert_listed_chunks_read_cleanly(out: Path) -> dict:
    manifest = read_manifest(out)
    listed = manifest["chunks"]
    assert listed and all(CHUNK_NAME.fullmatch(name) for name in listed)
    rows = sum(pq.read_table(path).num_rows for path in chunk_paths(out))
    assert rows == manifest["rows"]
    assert len(read_steps(out)) == manifest["rows"]
    return manifest


@pytest.mark.sumo
def test_sigkill_mid_run_leaves_every_listed_chunk_readable_and_no_temp_file_looks_like_a_chunk(tmp_path):
    process, out = _start_run(tmp_path)
    _wait_for_chunks(process, out, 3)
    process.send_signal(signal.SIGKILL)
    process.communicate(timeout=30)
    assert process.returncode == -signal.SIGKILL
    manifest = _assert_listed_chunks_read_cleanly(out)
    assert manifest["status"] == "running"
    listed = manifest["chunks"]
    on_disk = sorted(p.name for p in (out / STEPS_DIR).iterdir())
    chunk_like = [name for name in on_disk if CHUNK_NAME.fullmatch(name)]
    others = [name for name in on_disk if not CHUNK_NAME.fullmatch(name)]
    # a temp file (".part-NNNNN.parquet.tmp-PID") is never named like a chunk, so a glob skips it
    assert all(name.startswith(".") and ".tmp-" in name for name in others), others
    assert sorted((out / STEPS_DIR).glob(CHUNK_GLOB)) == [out / STEPS_DIR / n for n in chunk_like]
    # at most one complete chunk renamed in place whose manifest update the kill prevented
    assert chunk_like[: len(listed)] == listed and len(chunk_like) - len(listed) <= 1
    for name in chunk_like:
        pq.read_table(out / STEPS_DIR / name)


@pytest.mark.sumo
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_sigint_and_sigterm_stop_the_run_with_exit_130_and_say_where(tmp_path, sig):
    process, out = _start_run(tmp_path)
    _wait_for_chunks(process, out, 1)
    process.send_signal(sig)
    stdout, stderr = process.communicate(timeout=60)
    assert process.returncode == EXIT_INTERRUPTED, stderr
    manifest = _assert_listed_chunks_read_cleanly(out)
    assert manifest["status"] == "interrupted"
    assert manifest["last_t_s"] is not None and 0 < manifest["last_t_s"] < 3000.0
    steps = read_steps(out, ["t_s"])
    assert steps["t_s"].max() == pytest.approx(manifest["last_t_s"])
    run = read_run_record(out)
    assert run["status"] == "interrupted" and run["interrupted_by"] == sig.name
    assert (out / SUMMARY_FILE).is_file()
    stopped = re.search(rf"stopped by {sig.name} at t = ([0-9.]+) s", stdout)
    assert stopped, stdout
    assert abs(float(stopped.group(1)) - manifest["last_t_s"]) <= STEP_S + 0.05
    assert f"{out}/{STEPS_DIR}" in stdout[stopped.start():]


# --------------------------------------------------------------------------- success path


@pytest.mark.sumo
def test_run_prints_the_fleet_table_and_summary_reprints_it(tmp_path, capsys):
    experiment = _write(tmp_path / "short.toml", SHORT_RUN)
    out = tmp_path / "run"
    assert main(["run", str(experiment), "--out", str(out), "--quiet"]) == 0
    printed = capsys.readouterr().out
    assert "run id short-" in printed and "SUMO trouble:" in printed
    table = printed[printed.index("fleet summary"):]
    for header in ("mass_rmse_kg", "mass_rmse_pct", "slope_rmse_deg", "converged_5%"):
        assert header in table
    for estimator in ("mffrls", "imm_ckf", "ffrls", "ckf_kinematic"):
        assert re.search(rf"^{estimator}\s", table, re.MULTILINE), estimator
    assert read_manifest(out)["status"] == "complete"
    assert main(["summary", str(out)]) == 0
    reprinted = capsys.readouterr().out
    assert reprinted.strip() in table


# --------------------------------------------------------------------------- bad input

#: (id, experiment text, substrings the error must contain besides the file name)
BAD_EXPERIMENTS = [
    ("top-unknown-key", 'colour = "zebra"\n', ["colour", "zebra"]),
    ("run-unknown-key", "[run]\ndurations = 61.25\n", ["[run]", "durations", "61.25"]),
    ("fleet-unknown-key", "[fleet]\ntrucks = 4321\n", ["[fleet]", "trucks", "4321"]),
    ("sensors-unknown-key", "[sensors]\naccel_noise = 0.0375\n", ["[sensors]", "accel_noise", "0.0375"]),
    ("faults-unknown-key",
     '[[faults]]\nkind = "outlier"\nsignal = "engine_torque_Nm"\ntimes_s = [28.0]\nmagnitud = 1234.5\n',
     ["[[faults]]", "magnitud", "1234.5"]),
    ("estimators-unknown-key", '[[estimators]]\nname = "m"\nkind = "mffrls"\nforgeting = 0.9876\n',
     ["[[estimators]]", "forgeting", "0.9876"]),
    ("estimators-unknown-hyperparameter",
     '[[estimators]]\nname = "m"\nkind = "mffrls"\nparams = { huber = 123.25 }\n',
     ["[[estimators]]", "huber", "123.25"]),
    ("scoring-unknown-key", "[scoring]\nwarmup = 12.5\n", ["[scoring]", "warmup", "12.5"]),
    ("network-unknown-key", '[network]\nfile = "zebra.net.xml"\n', ["[network]", "file", "zebra.net.xml"]),
    ("negative-load-kg", "[fleet]\nload = { kg = [-2500.5] }\n", ["[fleet]", "load.kg", "-2500.5"]),
    ("negative-load-fraction", "[fleet]\nload = { fraction = [-0.25] }\n", ["[fleet]", "load.fraction", "-0.25"]),
    ("negative-initial-mass",
     '[[estimators]]\nname = "m"\nkind = "mffrls"\nparams = { initial_mass_kg = -7500.5 }\n',
     ["initial_mass_kg", "-7500.5"]),
    ("negative-sensor-noise", "[sensors]\naccel_noise_mps2 = -0.0375\n", ["[sensors]", "accel_noise_mps2", "-0.0375"]),
    ("negative-torque-noise", "[sensors]\ntorque_noise_rel = -0.0125\n", ["[sensors]", "torque_noise_rel", "-0.0125"]),
    ("negative-burst-sigma",
     '[[faults]]\nkind = "burst"\nsignal = "accel_long_mps2"\ntimes_s = [32.0]\nduration_s = 5.0\nsigma = -0.375\n',
     ["[[faults]]", "sigma", "-0.375"]),
    ("negative-estimator-noise",
     '[[estimators]]\nname = "k"\nkind = "ckf_kinematic"\nparams = { measurement_noise = [-0.00125, 0.001] }\n',
     ["measurement_noise", "-0.00125"]),
    ("negative-duration", "[run]\nduration_s = -60.5\n", ["[run]", "duration_s", "-60.5"]),
    ("wrong-type", '[run]\nduration_s = "zebra"\n', ["[run]", "duration_s", "zebra"]),
    ("missing-network-spec", '[network]\nspec = "absent_spec.toml"\n', ["[network]", "spec", "absent_spec.toml"]),
    ("not-toml", "name = \n", ["not valid TOML"]),
]


@pytest.mark.sumo
@pytest.mark.parametrize("text,expected", [c[1:] for c in BAD_EXPERIMENTS], ids=[c[0] for c in BAD_EXPERIMENTS])
def test_bad_experiment_exits_2_naming_the_file_key_and_value(tmp_path, capsys, text, expected):
    experiment = _write(tmp_path / "bad.toml", text)
    out = tmp_path / "run"
    assert main(["run", str(experiment), "--out", str(out), "--quiet"]) == EXIT_BAD_INPUT
    error = capsys.readouterr().err
    assert error.startswith("massgrade: error: ")
    for part in [str(experiment), *expected]:
        assert part in error, f"{part!r} not in {error!r}"
    assert not out.exists(), "the experiment must be rejected before anything is built"


#: The cases of :data:`BAD_EXPERIMENTS` in ``[[estimators]]``, and a robust RLS's scale factor out of range.
BAD_VARIANTS = [c for c in BAD_EXPERIMENTS if "[[estimators]]" in c[1]] + [
    ("huber-k-not-positive", '[[estimators]]\nname = "m"\nkind = "mffrls_scaled"\nparams = { huber_k = -1.5 }\n',
     ["[[estimators]]", "huber_k", "-1.5"])]


@pytest.mark.parametrize("text,expected", [c[1:] for c in BAD_VARIANTS], ids=[c[0] for c in BAD_VARIANTS])
def test_estimators_command_refuses_the_variants_run_would_refuse(tmp_path, capsys, text, expected):
    assert len(BAD_VARIANTS) >= 5
    experiment = _write(tmp_path / "bad.toml", text)
    assert main(["estimators", str(experiment)]) == EXIT_BAD_INPUT
    error = capsys.readouterr().err.strip()
    assert error.startswith("massgrade: error: ") and "\n" not in error
    for part in [str(experiment), *expected]:
        assert part in error, f"{part!r} not in {error!r}"


@pytest.mark.sumo
def test_missing_experiment_file_exits_2_naming_it(tmp_path, capsys):
    absent = tmp_path / "absent_experiment.toml"
    assert main(["run", str(absent), "--out", str(tmp_path / "run")]) == EXIT_BAD_INPUT
    assert str(absent) in capsys.readouterr().err


@pytest.mark.sumo
def test_fleet_larger_than_the_slot_capacity_exits_2_naming_capacity_and_not_complete(tmp_path, capsys):
    experiment = _write(tmp_path / "cap.toml",
                        "seed = 3\n[run]\nduration_s = 30.0\ncapacity = 1\n[fleet]\nn_trucks = 4\n")
    out = tmp_path / "run"
    assert main(["run", str(experiment), "--out", str(out), "--quiet"]) == EXIT_BAD_INPUT
    error = capsys.readouterr().err
    assert "capacity" in error and "1" in error
    assert not (out / MANIFEST_FILE).exists() or read_manifest(out)["status"] != "complete"


@pytest.mark.sumo
def test_missing_sumo_files_exit_2_naming_the_file(tmp_path, capsys):
    scenario = tmp_path / "scenario"
    assert main(["net", "build", "--out", str(scenario), "--trucks", "2"]) == 0
    capsys.readouterr()
    net_file = next(scenario.glob("*.net.xml"))
    net_file.unlink()
    assert main(["net", "show", str(scenario), "--out", str(tmp_path / "png")]) == EXIT_BAD_INPUT
    assert str(net_file) in capsys.readouterr().err
    empty = tmp_path / "empty"
    empty.mkdir()
    assert main(["net", "show", str(empty)]) == EXIT_BAD_INPUT
    error = capsys.readouterr().err
    assert str(empty) in error and "*.sumocfg" in error


def test_summary_of_a_directory_without_a_run_exits_2_naming_the_file(tmp_path, capsys):
    assert main(["summary", str(tmp_path)]) == EXIT_BAD_INPUT
    assert str(tmp_path / SUMMARY_FILE) in capsys.readouterr().err


def test_starting_sumo_on_a_missing_configuration_names_it(tmp_path):
    absent = tmp_path / "absent.sumocfg"
    with pytest.raises(FileNotFoundError, match=re.escape(str(absent))):
        start_simulation(absent, STEP_S, 1)
