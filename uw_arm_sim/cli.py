"""``uwarm``: the project's command line (bag info, the paper's figures, recording).

One ``cmd_<verb>`` function per verb and one line in :data:`VERBS` to add one.
Only ``record`` needs rclpy, and imports it when it runs, so the analysis
verbs work without a ROS installation.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path

from rosbags.highlevel import AnyReaderError
from rosbags.rosbag2 import ReaderError

from uw_arm_sim import topics

#: What a verb reports as "uwarm VERB: error: ..." rather than a traceback.
USER_ERRORS = (OSError, ValueError, ReaderError, AnyReaderError)


def cmd_info(args: argparse.Namespace) -> int:
    from uw_arm_sim.bagio import bag_info, format_bag_info

    print(format_bag_info(bag_info(args.bag)))
    return 0


def setup_info(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("bag", help="bag directory (or .mcap file)")


def cmd_plot(args: argparse.Namespace) -> int:
    from uw_arm_sim.figures import figures, load_runs, summary_table

    labels = args.label or [Path(bag).name for bag in args.bags]
    if len(labels) != len(args.bags):
        raise ValueError(f"{len(labels)} --label given for {len(args.bags)} bags")
    if len(set(labels)) != len(labels):
        raise ValueError(f"run labels must differ, got {labels}")
    runs = load_runs(dict(zip(labels, args.bags, strict=True)))
    for path in figures(runs, args.out):
        print(f"wrote {path}")
    print(summary_table(runs))
    return 0


def setup_plot(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("bags", nargs="+", metavar="BAG", help="bag directories, one per run")
    parser.add_argument("--out", default="figures", help="directory for the PNGs (%(default)s)")
    parser.add_argument(
        "--label", nargs="+", metavar="NAME", help="run names, one per BAG (default: bag names)"
    )


def cmd_record(args: argparse.Namespace) -> int:
    from rclpy.parameter import Parameter

    from uw_arm_sim import recorder

    overrides = [
        Parameter("bag_path", value=args.output),
        Parameter("topics", value=args.topics or list(topics.GRAPH_TOPICS)),
        Parameter("overwrite", value=not args.no_overwrite),
    ]
    # An explicit argv keeps rclpy from parsing uwarm's own arguments.
    argv = ["uwarm-record", "--ros-args", *args.ros_args] if args.ros_args else ["uwarm-record"]
    return recorder.main(args=argv, parameter_overrides=overrides)


def setup_record(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--output", "-o", required=True, help="bag directory to write")
    parser.add_argument(
        "topics", nargs="*", metavar="TOPIC", help="topics to record (default: every graph topic)"
    )
    parser.add_argument(
        "--no-overwrite", action="store_true", help="fail if the bag directory exists"
    )
    parser.add_argument(
        "--ros-args",
        dest="ros_args",
        nargs=argparse.REMAINDER,
        default=[],
        help="ROS arguments for the recorder node (remaps, log level, ...)",
    )


def cmd_repair(args: argparse.Namespace) -> int:
    from uw_arm_sim.repair import format_result, repair

    print(format_result(repair(args.bag, keep_original=args.keep_original, force=args.force)))
    return 0


def setup_repair(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("bag", help="bag directory (or its .mcap file)")
    parser.add_argument(
        "--keep-original", action="store_true",
        help="keep the cut-off file as <name>.mcap.orig beside the repaired one",
    )
    parser.add_argument(
        "--force", action="store_true", help="rewrite metadata.yaml even if the bag looks whole"
    )


Verb = tuple[str, Callable[[argparse.ArgumentParser], None], Callable[[argparse.Namespace], int]]

#: name -> (one-line help, parser setup, command)
VERBS: dict[str, Verb] = {
    "info": ("print what a bag holds, like ros2 bag info", setup_info, cmd_info),
    "plot": ("the paper's Figs. 3-8 and a summary table from bags", setup_plot, cmd_plot),
    "record": ("record the graph topics to a bag until Ctrl-C", setup_record, cmd_record),
    "repair": ("make a bag cut off by a kill readable again", setup_repair, cmd_repair),
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="uwarm", description="Tools for the undersea arm simulation's recordings."
    )
    sub = parser.add_subparsers(dest="verb", required=True, metavar="VERB")
    for name, (help_text, setup, command) in VERBS.items():
        verb = sub.add_parser(name, help=help_text, description=help_text)
        setup(verb)
        verb.set_defaults(command=command)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.command(args)
    except USER_ERRORS as err:
        print(f"uwarm {args.verb}: error: {err}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
