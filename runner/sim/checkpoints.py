"""Checkpoints of the fleet loop: SUMO's saved state and the pickled loop, to resume a stopped run.

After chunk NNNNN was handed to the recorder's writer the loop may save
``checkpoint/sumo-NNNNN.xml`` (``libsumo.simulation.saveState``) and
``checkpoint/loop-NNNNN.pkl`` (names: :func:`analysis.rundir.checkpoint_names`);
the :data:`KEPT_CHECKPOINTS` newest are kept (the newest one's chunk may still be
in the writer, and the one before may be lost with a damaged chunk).  A
checkpoint is usable once chunk NNNNN is listed in ``manifest.json``: every
row before it is then on disk.  Resuming takes the newest checkpoint whose
chunk and all earlier chunks read back whole (:func:`latest_checkpoint`): a
truncated or corrupted chunk sends it back to the checkpoint before, and a
corrupted manifest is replaced by the chunks on disk.  Only ``--resume``
unpickles a loop file.

A loop file is one header line, ``massgrade checkpoint <version>``, then the
pickle of ``(step index, FleetLoop)``.  :data:`CHECKPOINT_VERSION` names the
pickled state's layout; a file of another version (a file without the header
is version 1) is refused before it is unpickled.
"""

from __future__ import annotations

import pickle
from pathlib import Path

import libsumo

from analysis.rundir import (
    CHECKPOINT_DIR, CHECKPOINT_LOOP_GLOB, CHECKPOINT_STATE_GLOB, CHUNK_GLOB, STEPS_DIR, CorruptFileError,
    checkpoint_names, chunk_index, chunk_name, read_chunk, read_manifest, version_error,
)
from runner.experiment.schema import Experiment
from runner.sim.sumo_io import start_simulation
from sumo_net.files import write_atomically

#: Layout of the pickled loop state.  Raise it whenever that state changes so that an
#: older loop cannot go on correctly (an attribute of the loop, its components or an
#: estimator added, removed or changed in meaning).
CHECKPOINT_VERSION = 5
#: Checkpoints kept on disk: the newest one and those of the chunks before it.
KEPT_CHECKPOINTS = 3
#: The header of a loop file, followed by the version and a newline.
HEADER = b"massgrade checkpoint "


def save_checkpoint(loop, step_index: int) -> None:
    """Save SUMO's state and ``loop`` (a :class:`runner.sim.loop.FleetLoop`) after its newest handed-off chunk.

    Nothing is saved before the first chunk; only the :data:`KEPT_CHECKPOINTS`
    newest checkpoints are kept.
    """
    chunks = loop.recorder.chunk_names
    if not chunks:
        return
    directory = loop.recorder.run_dir / CHECKPOINT_DIR
    chunk = len(chunks) - 1
    state_name, loop_name = checkpoint_names(chunk)
    write_atomically(directory / state_name, lambda tmp: libsumo.simulation.saveState(str(tmp)))
    payload = HEADER + f"{CHECKPOINT_VERSION}\n".encode() + pickle.dumps((step_index, loop))
    write_atomically(directory / loop_name, lambda tmp: tmp.write_bytes(payload))
    for pattern in (CHECKPOINT_STATE_GLOB, CHECKPOINT_LOOP_GLOB):
        for old in directory.glob(pattern):
            if chunk_index(old.name) <= chunk - KEPT_CHECKPOINTS:
                old.unlink(missing_ok=True)


def _written_chunks(run_dir: Path) -> set[str] | None:
    """The chunks the manifest lists; those on disk when it is corrupted; None without a manifest."""
    try:
        return set(read_manifest(run_dir)["chunks"])
    except FileNotFoundError:
        return None
    except CorruptFileError:
        return {path.name for path in (Path(run_dir) / STEPS_DIR).glob(CHUNK_GLOB)}


def _chunk_reads(path: Path) -> bool:
    """The chunk file decodes whole: its footer, and every page matching its checksum."""
    try:
        read_chunk(path)
    except (CorruptFileError, FileNotFoundError):
        return False
    return True


def latest_checkpoint(run_dir: Path) -> tuple[Path, Path] | None:
    """The newest usable checkpoint of a run: (SUMO state, pickled loop), or None (module docstring).

    Usable: both files exist, and its chunk and every earlier one are written
    (:func:`_written_chunks`) and read back whole.
    """
    directory = Path(run_dir) / CHECKPOINT_DIR
    written = _written_chunks(run_dir) if directory.is_dir() else None
    if not written:
        return None
    steps, intact = Path(run_dir) / STEPS_DIR, {}

    def whole(chunk: int) -> bool:
        if chunk not in intact:
            intact[chunk] = chunk_name(chunk) in written and _chunk_reads(steps / chunk_name(chunk))
        return intact[chunk]

    for loop_file in sorted(directory.glob(CHECKPOINT_LOOP_GLOB), reverse=True):
        chunk = chunk_index(loop_file.name)
        state = directory / checkpoint_names(chunk)[0]
        if state.is_file() and all(whole(k) for k in range(chunk + 1)):
            return state, loop_file
    return None


def checkpoint_version(loop_file: Path) -> int:
    """The version in a loop file's header (1 for a file without one)."""
    with open(loop_file, "rb") as file:
        line = file.readline()
    return int(line[len(HEADER):]) if line.startswith(HEADER) else 1


def load_checkpoint(loop_file: Path) -> tuple[int, object]:
    """(last step index done, the pickled loop) of a loop file.

    Raises
    ------
    SchemaVersionError
        The file's version is not :data:`CHECKPOINT_VERSION` (one line naming both).
    """
    version = checkpoint_version(loop_file)
    if version != CHECKPOINT_VERSION:
        raise version_error(loop_file, "checkpoint", version, (CHECKPOINT_VERSION,),
                            "run the experiment again without --resume")
    data = Path(loop_file).read_bytes()
    return pickle.loads(data[data.index(b"\n") + 1:])


def resume_loop(experiment: Experiment, sumocfg: Path, run_dir: Path) -> tuple[object, int]:
    """Start SUMO from the run's latest checkpoint; (the loop as saved, the first step still to do).

    Raises
    ------
    FileNotFoundError
        The run has no usable checkpoint.
    SchemaVersionError
        Its checkpoint is of another version (:func:`load_checkpoint`).
    """
    found = latest_checkpoint(run_dir)
    if found is None:
        raise FileNotFoundError(f"{run_dir}: no usable checkpoint to resume from (see {CHECKPOINT_DIR}/)")
    state, loop_file = found
    last_step, loop = load_checkpoint(loop_file)
    cfg = experiment.run
    start_simulation(sumocfg, cfg.step_s, experiment.seed, (*cfg.sumo_options, "--load-state", str(state)))
    for vid in loop.slots.active_ids:
        libsumo.vehicle.setImperfection(vid, 0.0)  # as when the trucks departed (runner.sim.loop)
    loop.restart_checkpoint_clock()  # the pickled time is another process's clock
    return loop, last_step + 1
