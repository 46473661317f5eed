"""``python -m runner.bench.analysis`` (a line of ``make bench-quick``): analysis time against loop time.

One process: the built-in default experiment with ``trucks`` trucks on the
memory bench's network (:func:`runner.bench.memory.memory_experiment`) for
``sim_s`` simulated seconds is run without its report
(:func:`runner.execute.run.run_experiment`); then the finished run is
analysed again, each part timed on its own with ``time.perf_counter``:

* ``scores`` — :func:`analysis.metrics.summary.summarize_run`, the per-truck summary;
* ``report`` — :func:`analysis.report.report.write_report`, which computes the
  driving conditions and the maps of its shown variants in one shared pass over
  the steps and renders every table and figure.

The output ends with one line::

    analysis trucks=200 sim_s=1800 loop_s=… analysis_s=… ratio=… scores_s=… report_s=… cpu_ratio=…

with ``loop_s`` the loop's wall time (``run.json``), ``analysis_s`` = scores + report
and ``ratio`` = analysis_s / loop_s.  The target is ratio ≤ 0.25.  On a machine shared with
other jobs wall times say more about the others than about this process, so ``cpu_ratio``
divides the same in CPU time (``time.process_time``; netconvert and other children not
counted): the analysis's, over the run's less the summary it computes (the loop, mostly).
``--keep DIR --reuse`` analyses the run an earlier ``--keep DIR`` kept once more (the loop's
wall time from its ``run.json``; ``cpu_ratio`` then NaN).
"""

from __future__ import annotations

import argparse
import dataclasses
import tempfile
import time
from pathlib import Path

from analysis.metrics.summary import summarize_run
from analysis.report.report import write_report
from analysis.rundir import read_run_record, read_trucks
from runner.bench.memory import memory_experiment
from runner.execute.run import run_experiment

#: The issue's target for analysis_s / loop_s.
TARGET_RATIO = 0.25


def bench_analysis(workdir: Path, n_trucks: int = 200, sim_s: float = 1800.0, reuse: bool = False) -> dict:
    """Run the experiment into ``workdir/run`` without its report, then time its analysis (module docstring).

    With ``reuse`` the run already in ``workdir/run`` (kept by an earlier ``--keep``) is analysed again
    and its loop is not run: ``loop_s`` is its recorded wall time, the CPU times of its loop are not
    known (``loop_cpu_s`` and ``cpu_ratio`` NaN).

    Returns
    -------
    dict
        ``trucks``, ``sim_s``, ``truck_steps``, ``loop_s``, ``scores_s``, ``report_s``, ``analysis_s``, ``ratio``,
        ``loop_cpu_s``, ``analysis_cpu_s``, ``cpu_ratio``.
    """
    run_dir = workdir / "run"
    cpu_run = float("nan")
    if not reuse:
        experiment = memory_experiment(n_trucks, sim_s)
        experiment = dataclasses.replace(experiment, run=dataclasses.replace(experiment.run, report=False))
        cpu_start = time.process_time()
        run_experiment(experiment, run_dir, progress=False)
        cpu_run = time.process_time() - cpu_start
    record = read_run_record(run_dir)
    if reuse:
        n_trucks, sim_s = read_trucks(run_dir)["truck_id"].nunique(), record["simulated_s"]
    start, cpu_start = time.perf_counter(), time.process_time()
    summarize_run(run_dir)
    scored, cpu_scored = time.perf_counter(), time.process_time()
    write_report(run_dir)
    reported, cpu_reported = time.perf_counter(), time.process_time()
    analysis_s = reported - start
    loop_cpu_s = cpu_run - (cpu_scored - cpu_start)
    return {"trucks": n_trucks, "sim_s": sim_s, "truck_steps": record["truck_steps"], "loop_s": record["wall_s"],
            "scores_s": scored - start, "report_s": reported - scored, "analysis_s": analysis_s,
            "ratio": analysis_s / record["wall_s"], "loop_cpu_s": loop_cpu_s,
            "analysis_cpu_s": cpu_reported - cpu_start, "cpu_ratio": (cpu_reported - cpu_start) / loop_cpu_s}


def analysis_line(result: dict) -> str:
    """The bench's result line (module docstring)."""
    return (f"analysis trucks={result['trucks']} sim_s={result['sim_s']:g} loop_s={result['loop_s']:.1f} "
            f"analysis_s={result['analysis_s']:.1f} ratio={result['ratio']:.3f} scores_s={result['scores_s']:.1f} "
            f"report_s={result['report_s']:.1f} cpu_ratio={result['cpu_ratio']:.3f}")


def main(argv: list[str] | None = None) -> int:
    """Print the analysis line; exit 0 when the ratio meets :data:`TARGET_RATIO`, else 1."""
    parser = argparse.ArgumentParser(prog="python -m runner.bench.analysis", description=__doc__.splitlines()[0])
    parser.add_argument("--trucks", type=int, default=200)
    parser.add_argument("--sim-s", type=float, default=1800.0, help="simulated time")
    parser.add_argument("--keep", type=Path, help="write the run here and keep it (default: a temporary folder)")
    parser.add_argument("--reuse", action="store_true",
                        help="analyse the run kept in --keep again, without running it (--trucks, --sim-s: its own)")
    args = parser.parse_args(argv)
    if args.reuse and args.keep is None:
        parser.error("--reuse needs --keep DIR (the folder of an earlier --keep)")
    if args.keep is not None:
        args.keep.mkdir(parents=True, exist_ok=True)
        result = bench_analysis(args.keep, args.trucks, args.sim_s, args.reuse)
    else:
        with tempfile.TemporaryDirectory(prefix="massgrade-analysis-") as tmp:
            result = bench_analysis(Path(tmp), args.trucks, args.sim_s)
    print(analysis_line(result), flush=True)
    return 0 if result["ratio"] <= TARGET_RATIO else 1


if __name__ == "__main__":
    raise SystemExit(main())
