"""``massgrade scores``: fleet scores of a run with bootstrap CIs, overall and per driving condition."""

from __future__ import annotations

import argparse

from sumo_net import arguments


def _cmd_scores(args: argparse.Namespace) -> int:
    from analysis.metrics.registry import check_metric
    from analysis.metrics.scores import metric_table, write_scores
    from analysis.metrics.summary import N_RESAMPLES

    for metric in args.metric:
        check_metric(metric, "scores", args.run_dir)
    resamples = N_RESAMPLES if args.resamples is None else args.resamples
    scores, paths = write_scores(args.run_dir, args.out, args.estimators, n_resamples=resamples, seed=args.seed)
    for metric in args.metric:
        table = metric_table(scores.fleet, metric, args.run_dir)
        print(f"{metric}: per-truck value, mean over trucks [95 % bootstrap CI over trucks]")
        print(table.to_string() if not table.empty else "(no truck has a value)")
        print()
    print("wrote " + ", ".join(map(str, paths)))
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``scores`` to the subcommands."""
    from analysis.metrics.registry import metrics_of

    scores = sub.add_parser("scores", help="fleet scores with bootstrap CIs, overall and per driving condition")
    scores.add_argument("run_dir")
    scores.add_argument("--estimator", "--estimators", dest="estimators", nargs="+", metavar="NAME",
                        help="estimator variants (default: all of the run)")
    scores.add_argument("--metric", nargs="+", default=["rmse"],
                        help=f"metrics to print: {', '.join(metrics_of('scores'))} (default: rmse); every metric "
                             "is in fleet_scores.csv")
    scores.add_argument("--out", help="directory of the score files (default: RUN_DIR)")
    scores.add_argument("--seed", type=arguments.seed, default=0, help="bootstrap seed (default 0)")
    scores.add_argument("--resamples", type=arguments.positive_int, help="bootstrap resamples (default 2000)")
    scores.set_defaults(func=_cmd_scores)
