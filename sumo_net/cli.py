"""``massgrade net build`` and ``massgrade net show``: scenarios and their drawings."""

from __future__ import annotations

import argparse

from sumo_net import arguments


def _cmd_net_build(args: argparse.Namespace) -> int:
    from sumo_net.scenario import build_scenario
    from sumo_net.summary import format_table, geometry_summary

    fleet = {"n_trucks": args.trucks} if args.trucks is not None else None
    scenario = build_scenario(args.spec, fleet, args.seed, args.out)
    print(format_table(geometry_summary(scenario)))
    print(f"\nwrote {scenario.net_file}, {scenario.route_file}, {scenario.sumocfg_file}, {scenario.geometry_csv}")
    return 0


def _cmd_net_show(args: argparse.Namespace) -> int:
    from sumo_net.show import show_scenario

    for path in show_scenario(args.dir, args.out or args.dir):
        print(f"wrote {path}")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``net build`` and ``net show`` to the subcommands."""
    net = sub.add_parser("net", help="build or draw scenarios").add_subparsers(dest="net_command", required=True)
    build = net.add_parser("build", help="build a scenario: network, routes, sumocfg, geometry summary")
    build.add_argument("--spec", help="network spec TOML (default: the built-in default network)")
    build.add_argument("--seed", type=arguments.seed, default=1)
    build.add_argument("--trucks", type=arguments.positive_int, help="number of trucks in the route file (default 48)")
    build.add_argument("--out", required=True, help="output directory")
    build.set_defaults(func=_cmd_net_build)
    show = net.add_parser("show", help="draw plan view and elevation profile per route to PNG")
    show.add_argument("dir", help="a scenario directory written by 'net build'")
    show.add_argument("--out", help="PNG directory (default: the scenario directory)")
    show.set_defaults(func=_cmd_net_show)
