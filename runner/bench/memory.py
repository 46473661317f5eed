"""``python -m runner.bench.memory``: peak memory of a long, large run.

A run of 500 trucks for one simulated hour, with the built-in default
experiment's sensors, faults and estimator set, recorded, scored and
reported like ``massgrade run`` does (steps streamed to parquet chunks, then
:func:`analysis.metrics.summary.summarize_run` and :func:`analysis.report.report.write_report`,
both reading the steps one truck group at a time,
:data:`analysis.rundir.MAX_ROWS_PER_GROUP`).  It runs in a child process so
that the parent can read the child's peak resident set size from the kernel,
``resource.getrusage(RUSAGE_CHILDREN).ru_maxrss`` (KiB on Linux), which
covers everything the run holds at its worst moment: libsumo, the recorder's
two row buffers (``[run] rows_per_chunk``), the pickled checkpoints, the
final scoring and the report.  To tell the phases apart, the parent also
samples the child's ``VmRSS`` (``/proc/<pid>/status``) twice a second
together with the run's files: ``recording`` while ``manifest.json`` says
``running``, ``scoring`` until ``summary.parquet`` is written, then
``report``.

The trucks drive on :func:`runner.bench.loop.bench_network` (copies of the
default ``rolling`` loop road, :data:`runner.bench.loop.TRUCKS_PER_LOOP` trucks
per copy), departing ``depart_spacing_s`` apart, so that all of them are on
the road within the first minutes.  The output ends with one line::

    peak_rss_mb=… limit_mb=2000 truck_steps=… wall_s=… loop_s=… scoring_s=… report_s=… recording_mb=… scoring_mb=…
    report_mb=… PASS

(one line; MB = 10⁶ bytes; ``loop_s`` from ``run.json``, ``scoring_s`` and ``report_s`` from the
phases' samples).  Exit 0 on PASS, 1 on FAIL.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import re
import resource
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from analysis.rundir import MANIFEST_FILE, RUN_FILE, SUMMARY_FILE, read_manifest, read_run_record
from runner.bench.loop import TRUCKS_PER_LOOP, bench_network
from runner.experiment.schema import Experiment, load_experiment
from sumo_net.fleet_spec import FleetSpec

#: Peak resident set size allowed, bytes (2 GB).
LIMIT_BYTES = 2_000_000_000


def memory_experiment(n_trucks: int, duration_s: float, depart_spacing_s: float = 0.5) -> Experiment:
    """The built-in default experiment with ``n_trucks`` on the bench network for ``duration_s``.

    Laps are enough for every truck to stay on the road to the end (the loop
    road is 7 km; trucks drive at most 25 m/s).
    """
    experiment = load_experiment(None)
    laps = math.ceil(duration_s * 25.0 / 7000.0) + 1
    fleet = FleetSpec.validate({"n_trucks": n_trucks, "depart_spacing_s": depart_spacing_s, "loop_repeats": laps})
    return dataclasses.replace(
        experiment,
        name=f"memory{n_trucks}",
        network=bench_network(math.ceil(n_trucks / TRUCKS_PER_LOOP)),
        fleet=fleet,
        run=dataclasses.replace(experiment.run, duration_s=duration_s),
    )


def _child(run_dir: Path, n_trucks: int, duration_s: float) -> int:
    """The measured process: one full run into ``run_dir``."""
    from runner.execute.run import run_experiment

    run_experiment(memory_experiment(n_trucks, duration_s), run_dir, progress=False)
    return 0


#: Phases of a run told apart by :func:`_sample_rss`.
PHASES = ("recording", "scoring", "report")


def _sample_rss(process: subprocess.Popen, run_dir: Path, peaks: dict, starts: dict, interval_s: float = 0.5) -> None:
    """Keep the largest VmRSS of ``process`` per phase of :data:`PHASES` in ``peaks``, bytes, and the
    ``time.perf_counter`` of the first sample of each phase in ``starts``."""
    status = Path(f"/proc/{process.pid}/status")
    manifest = run_dir / MANIFEST_FILE
    while process.poll() is None:
        try:
            rss = int(re.search(r"VmRSS:\s+(\d+) kB", status.read_text()).group(1)) * 1024
            recording = not manifest.is_file() or read_manifest(run_dir)["status"] == "running"
        except (OSError, AttributeError, ValueError):  # the child is exiting, or a file is being replaced
            time.sleep(interval_s)
            continue
        phase = "recording" if recording else "report" if (run_dir / SUMMARY_FILE).is_file() else "scoring"
        peaks[phase] = max(peaks[phase], rss)
        starts.setdefault(phase, time.perf_counter())
        time.sleep(interval_s)


def measure(n_trucks: int, duration_s: float, workdir: Path) -> dict:
    """Run the experiment in a child process; its peak RSS (overall and per phase), truck-steps and wall time.

    Returns
    -------
    dict
        ``peak_rss_bytes`` (kernel, whole child), ``recording_bytes``,
        ``scoring_bytes`` and ``report_bytes`` (sampled peaks per phase), ``truck_steps``,
        ``wall_s``, ``loop_s`` (the loop's wall time, ``run.json``), ``scoring_s`` and ``report_s``
        (from the first sample of the phase to the first of the next one, or to the exit; ±0.5 s),
        ``returncode``.
    """
    run_dir = workdir / "run"
    command = [sys.executable, "-m", "runner.bench.memory", "--child", str(run_dir),
               "--trucks", str(n_trucks), "--duration-s", str(duration_s)]
    peaks, starts = dict.fromkeys(PHASES, 0), {}
    t0 = time.perf_counter()
    process = subprocess.Popen(command)
    sampler = threading.Thread(target=_sample_rss, args=(process, run_dir, peaks, starts), daemon=True)
    sampler.start()
    returncode = process.wait()
    end = time.perf_counter()
    sampler.join()
    peak_kib = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    record = read_run_record(run_dir) if (run_dir / RUN_FILE).is_file() else {"truck_steps": 0, "wall_s": 0.0}
    report_start = starts.get("report", end)
    return {"peak_rss_bytes": peak_kib * 1024, **{f"{phase}_bytes": peaks[phase] for phase in PHASES},
            "truck_steps": record["truck_steps"], "wall_s": end - t0, "loop_s": record["wall_s"],
            "scoring_s": report_start - starts.get("scoring", report_start), "report_s": end - report_start,
            "returncode": returncode}


def main(argv: list[str] | None = None) -> int:
    """Measure and print peak RSS, truck-steps, wall time and PASS/FAIL against 2 GB."""
    parser = argparse.ArgumentParser(prog="python -m runner.bench.memory", description=__doc__.splitlines()[0])
    parser.add_argument("--trucks", type=int, default=500)
    parser.add_argument("--duration-s", type=float, default=3600.0, help="simulated time")
    parser.add_argument("--keep", type=Path, help="write the run here and keep it (default: a temporary folder)")
    parser.add_argument("--child", type=Path, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.child is not None:
        return _child(args.child, args.trucks, args.duration_s)
    print(f"== memory: {args.trucks} trucks, {args.duration_s:g} s simulated, default estimator set ==", flush=True)
    if args.keep is not None:
        args.keep.mkdir(parents=True, exist_ok=True)
        result = measure(args.trucks, args.duration_s, args.keep)
    else:
        with tempfile.TemporaryDirectory(prefix="massgrade-memory-") as tmp:
            result = measure(args.trucks, args.duration_s, Path(tmp))
    ok = result["returncode"] == 0 and result["peak_rss_bytes"] <= LIMIT_BYTES
    print(f"peak_rss_mb={result['peak_rss_bytes'] / 1e6:.0f} limit_mb={LIMIT_BYTES / 1e6:.0f} "
          f"truck_steps={result['truck_steps']} wall_s={result['wall_s']:.0f} loop_s={result['loop_s']:.0f} "
          f"scoring_s={result['scoring_s']:.0f} report_s={result['report_s']:.0f} "
          + "".join(f"{phase}_mb={result[f'{phase}_bytes'] / 1e6:.0f} " for phase in PHASES) +
          f"{'PASS' if ok else 'FAIL'}")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
