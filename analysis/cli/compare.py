"""``massgrade compare``: the variants of one or more runs ranked and paired, written as CSV, Markdown and PNG."""

from __future__ import annotations

import argparse

from sumo_net import arguments


def _cmd_compare(args: argparse.Namespace) -> int:
    from analysis.compare.compare import compare_runs, format_comparison, run_compare
    from analysis.compare.paired import PairedComparison

    quantities = [args.quantity] if args.quantity else None
    result, written = run_compare(args.run_dirs, quantities, tuple(args.metric), args.estimators, args.reference,
                                  args.out, args.seed)
    if args.estimators is not None and len(args.estimators) == 2:
        a, b = args.estimators
        for quantity in dict.fromkeys(result.table["quantity"]):
            print(format_comparison(compare_runs(args.run_dirs, a, b, quantity, PairedComparison(seed=args.seed))))
    else:
        print(written[1].read_text())
    for path in written:
        print(f"wrote {path}")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``compare`` to the subcommands."""
    from analysis.metrics.registry import metrics_of

    compare = sub.add_parser("compare", help="variants ranked with CIs and paired per-truck tests, over one or more "
                                             "run or batch directories (CSV, Markdown, PNG)")
    compare.add_argument("run_dirs", nargs="+", metavar="RUN_DIR", help="run or batch directories (trucks pooled)")
    compare.add_argument("--estimator", "--estimators", dest="estimators", nargs="+", metavar="NAME",
                         help="variants to compare (default: all; exactly two also prints the paired A-vs-B text)")
    compare.add_argument("--quantity", choices=("slope", "mass"), help="default: every quantity the variants share")
    compare.add_argument("--metric", nargs="+", default=["rmse"], metavar="METRIC",
                         help=f"per-truck metric(s): {', '.join(metrics_of('compare'))} (default rmse)")
    compare.add_argument("--reference", help="variant the others are paired against (default: the best by mean)")
    compare.add_argument("--out", help="output directory (default: the first RUN_DIR)")
    compare.add_argument("--seed", type=arguments.seed, default=0, help="bootstrap seed (default 0)")
    compare.set_defaults(func=_cmd_compare)
