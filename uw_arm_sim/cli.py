"""``uwarm``: the project's command line (bags, the paper's figures, the live graph, sweeps).

One ``cmd_<verb>`` function per verb and one line in :data:`VERBS` to add one.
The verbs on the live graph (``record``, ``topics``, ``echo``, ``play``) need rclpy and
import it when they run, so ``info``, ``plot``, ``repair`` and ``sweep`` work without it.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path

from rosbags.highlevel import AnyReaderError
from rosbags.rosbag2 import ReaderError

from uw_arm_sim.graph import topics

#: Topics every graph shares, listed by ``uwarm topics --namespace`` too.
GLOBAL = (topics.PARAMETER_EVENTS, "/rosout")
#: What a verb reports as "uwarm VERB: error: ..." rather than a traceback.
USER_ERRORS = (OSError, ValueError, ReaderError, AnyReaderError)


def cmd_info(args: argparse.Namespace) -> int:
    from uw_arm_sim.bag.bagio import bag_info, format_bag_info

    print(format_bag_info(bag_info(args.bag, allow_damaged=args.allow_damaged)))
    return 0


ALLOW_DAMAGED_HELP = ("read a damaged bag's intact messages, or an incomplete recording's "
                      "(default: refuse it, naming the damage or the topics short; `uwarm "
                      "repair` keeps a damaged bag's in a readable copy)")


def setup_info(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("bag", help="bag directory (or .mcap file)")
    parser.add_argument("--allow-damaged", action="store_true", help=ALLOW_DAMAGED_HELP)


def cmd_plot(args: argparse.Namespace) -> int:
    from uw_arm_sim.experiment.figures import figures, load_runs, summary_table

    labels = _labels(args)
    runs = load_runs(dict(zip(labels, args.bags, strict=True)),
                     allow_damaged=args.allow_damaged)
    stopped = dict(_assignment(text, "--stopped") for text in args.stopped or ())
    unknown = sorted(set(stopped) - set(labels))
    if unknown:
        raise ValueError(f"--stopped names {', '.join(unknown)}, not a run label "
                         f"({', '.join(labels)})")
    for label, arrays in runs.items():
        if "incomplete" in arrays and not args.allow_damaged:
            raise ValueError(f"{arrays['incomplete']}; pass --allow-damaged to plot it")
        for key in ("damage", "incomplete"):
            if key in arrays:
                print(f"uwarm plot: {label}: {arrays[key]}", file=sys.stderr)
    for path in figures(runs, args.out, stopped=stopped):
        print(f"wrote {path}")
    print(summary_table(runs, stopped=stopped))
    return 0


def _assignment(text: str, flag: str) -> tuple[str, str]:
    label, eq, value = text.partition("=")
    if not eq or not label:
        raise ValueError(f"{flag} {text!r}: expected LABEL=WHY")
    return label, value


def setup_plot(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("bags", nargs="+", metavar="BAG", help="bag directories, one per run")
    parser.add_argument("--out", default="figures", help="directory for the PNGs (%(default)s)")
    parser.add_argument(
        "--label", nargs="+", metavar="NAME", help="run names, one per BAG (default: bag names)"
    )
    parser.add_argument("--allow-damaged", action="store_true", help=ALLOW_DAMAGED_HELP + "; "
                        "the table and figures then say which steps are missing")
    parser.add_argument(
        "--stopped", action="append", metavar="LABEL=WHY",
        help="the run LABEL stopped early (diverged, lost a peer, interrupted): the table "
        "says WHY in place of its errors and the figures mark its last step (repeatable)")


def cmd_record(args: argparse.Namespace) -> int:
    from rclpy.parameter import Parameter

    from uw_arm_sim.bag import recorder

    overrides = [
        Parameter("bag_path", value=args.output),
        # Every topic run.sh's recorder records, /parameter_events included (CONTRACT.md).
        Parameter("topics", value=args.topics or list(topics.RECORDED_TOPICS)),
        Parameter("overwrite", value=not args.no_overwrite),
    ]
    # An explicit argv keeps rclpy from parsing uwarm's own arguments.
    ros_args = ros_args_of(args)
    argv = ["uwarm-record", "--ros-args", *ros_args] if ros_args else ["uwarm-record"]
    return recorder.main(args=argv, parameter_overrides=overrides)


def add_namespace(parser: argparse.ArgumentParser, what: str) -> None:
    parser.add_argument(
        "--namespace", "-n", default="", metavar="NS",
        help=f"{what} the graph under /NS (as run.sh --namespace NS starts it; "
        "default: the graph at the root)")


def ros_args_of(args: argparse.Namespace) -> list[str]:
    """The verb's ROS arguments, ``--namespace NS`` as ``-r __ns:=/NS`` first."""
    ns = args.namespace.strip("/")
    if not ns:
        return list(args.ros_args)
    from rclpy.exceptions import InvalidNamespaceException
    from rclpy.validate_namespace import validate_namespace
    try:
        validate_namespace(f"/{ns}")
    except InvalidNamespaceException:
        raise ValueError(f"--namespace {args.namespace!r} is not a ROS namespace") from None
    return ["-r", f"__ns:=/{ns}", *args.ros_args]


def setup_record(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--output", "-o", required=True, help="bag directory to write")
    parser.add_argument(
        "topics", nargs="*", metavar="TOPIC",
        help="topics to record, as the graph names them at the root (default: every "
        "graph topic, the latched ones and /parameter_events, as run.sh records)"
    )
    add_namespace(parser, "record")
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
    from uw_arm_sim.bag.repair import format_result, repair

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


def cmd_topics(args: argparse.Namespace) -> int:
    from uw_arm_sim.graph import introspect

    with introspect.graph_node(ros_args_of(args)) as node:
        rows = introspect.discover_topics(node, args.wait, args.include_hidden_topics,
                                          args.spin_time)
        if args.namespace.strip("/"):  # the namespace's topics and the global ones
            inner = topics.in_namespace("/", args.namespace)
            rows = [row for row in rows if row[0].startswith(inner) or row[0] in GLOBAL]
    print(introspect.format_topics(rows, show_types=not args.no_types))
    return 0


def setup_topics(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--include-hidden-topics", action="store_true", help="also list hidden topics (_name)"
    )
    parser.add_argument("--no-types", action="store_true", help="names only, without [type]")
    add_namespace(parser, "list")
    parser.add_argument(
        "--spin-time", type=float, default=3.5, metavar="S",
        help="least time to wait for discovery, s, as ros2cli's (%(default)s: one discovery "
        "announcement period and a margin); then until the graph has not changed for 0.5 s",
    )
    parser.add_argument(
        "--wait", type=float, default=10.0, metavar="S",
        help="longest wait for discovery, s (%(default)s)",
    )
    parser.add_argument(
        "--ros-args", dest="ros_args", nargs=argparse.REMAINDER, default=[],
        help="ROS arguments (remaps, log level, ...)",
    )


def cmd_echo(args: argparse.Namespace) -> int:
    from uw_arm_sim.graph import introspect, msg_text
    from uw_arm_sim.graph.convert import message_class

    topic = topics.in_namespace(introspect.full_topic_name(args.topic), args.namespace)
    length = None if args.full_length else args.truncate_length

    def write(msg: object) -> None:
        if args.csv:
            print(msg_text.to_csv(msg, truncate_length=length), flush=True)
        else:
            print(msg_text.to_yaml(msg, truncate_length=length), end="---\n", flush=True)

    try:
        with introspect.graph_node(ros_args_of(args)) as node:
            msgtype, publishers = introspect.wait_for_type(node, topic, args.wait)
            qos = introspect.choose_qos(
                publishers, args.qos_reliability, args.qos_durability, args.qos_depth
            )
            introspect.echo(node, topic, message_class(msgtype), qos, write,
                            once=args.once, timeout_s=args.timeout, count=args.count)
    except KeyboardInterrupt:
        pass
    except BrokenPipeError:
        introspect.quiet_broken_pipe()
    return 0


def setup_echo(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("topic", help="topic to print, e.g. /joint_states (type from the "
                        "graph); with --namespace NS, /NS/joint_states")
    add_namespace(parser, "read")
    parser.add_argument("--once", action="store_true", help="print the first message and exit")
    parser.add_argument("--count", type=int, metavar="N",
                        help="print N messages, then exit")
    parser.add_argument(
        "--csv", action="store_true", help="each message as one line of comma-separated fields"
    )
    parser.add_argument("--timeout", type=float, metavar="S", help="stop after S seconds")
    parser.add_argument(
        "--qos-reliability", choices=["reliable", "best_effort"],
        help="reader reliability (default: what every publisher offers)",
    )
    parser.add_argument(
        "--qos-durability", choices=["transient_local", "volatile"],
        help="reader durability (default: what every publisher offers)",
    )
    parser.add_argument("--qos-depth", type=int, metavar="N", help="reader depth (default 5)")
    parser.add_argument(
        "--truncate-length", "-l", type=int, default=128, metavar="N",
        help="cut arrays and strings longer than N (%(default)s)",
    )
    parser.add_argument("--full-length", "-f", action="store_true", help="cut nothing")
    parser.add_argument(
        "--wait", type=float, default=5.0, metavar="S",
        help="longest wait for a publisher of the topic, s (%(default)s)",
    )
    parser.add_argument(
        "--ros-args", dest="ros_args", nargs=argparse.REMAINDER, default=[],
        help="ROS arguments (remaps, log level, ...)",
    )


def cmd_play(args: argparse.Namespace) -> int:
    from uw_arm_sim.bag import player

    return player.main(
        args.bag, args.topics, rate=args.rate, loop=args.loop, clock=args.clock,
        delay_s=args.delay, wait_for_subscribers_s=args.wait_for_subscribers,
        ack_timeout_ms=args.wait_for_all_acked, keep_alive=args.keep_alive,
        ros_args=ros_args_of(args), allow_damaged=args.allow_damaged,
        wait_for_readers_s=None if args.no_wait else args.wait,
    )


def setup_play(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("bag", help="bag directory (or .mcap file)")
    parser.add_argument(
        "--topics", nargs="+", metavar="TOPIC", help="topics to replay (default: all)"
    )
    add_namespace(parser, "replay into")
    parser.add_argument(
        "--rate", "-r", type=float, default=1.0, help="playback speed factor (%(default)s)"
    )
    parser.add_argument("--loop", "-l", action="store_true", help="replay until Ctrl-C")
    parser.add_argument("--allow-damaged", action="store_true", help=ALLOW_DAMAGED_HELP)
    parser.add_argument(
        "--clock", action=argparse.BooleanOptionalAction, default=False,
        help="publish /clock with the log time of each replayed step, in place of the "
        "recorded /clock (default: no; the recorded /clock then plays as a topic)",
    )
    parser.add_argument(
        "--delay", type=float, default=0.0, metavar="S", help="wait S s before playing"
    )
    parser.add_argument(
        "--wait", type=float, default=30.0, metavar="S",
        help="before playing, wait until a reader has matched a replayed topic and "
        "discovery has settled (1 s without a new match), at most S s, then fail "
        "(%(default)s); the default, so readers started first get every message",
    )
    parser.add_argument(
        "--no-wait", action="store_true", help="play at once, whoever reads (ros2 bag play's "
        "default)",
    )
    parser.add_argument(
        "--wait-for-subscribers", type=float, nargs="?", const=30.0, metavar="S",
        help="wait instead until every replayed topic has a subscriber (at most S s, 30 if "
        "not given)",
    )
    parser.add_argument(
        "--wait-for-all-acked", type=int, default=10000, metavar="MS",
        help="at the end, wait up to MS ms for readers to acknowledge everything "
        "(0: no limit, -1: no wait; %(default)s)",
    )
    parser.add_argument(
        "--keep-alive", "-k", action="store_true",
        help="stay until Ctrl-C after the end, so late readers get the transient-local history",
    )
    parser.add_argument(
        "--ros-args", dest="ros_args", nargs=argparse.REMAINDER, default=[],
        help="ROS arguments for the player node (remaps, log level, ...)",
    )


def cmd_sweep(args: argparse.Namespace) -> int:
    """``uwarm sweep``: run the spec, write the table and the plots, print a summary."""
    from uw_arm_sim.experiment.arm_scenario import ArmScenario
    from uw_arm_sim.experiment.sweep.report import plot, summary, write_csv
    from uw_arm_sim.experiment.sweep.run import run_sweep
    from uw_arm_sim.experiment.sweep.spec import base_scenario, estimate_names, spec_from_args
    from uw_arm_sim.graph.progress import Progress

    spec = spec_from_args(args)
    base = base_scenario(spec.scenario)
    total = len(spec.points()) * len(spec.modes)
    scheduler = "dask" if args.dask else args.scheduler
    arm = f" of arm {base.description.name!r}" if isinstance(base, ArmScenario) else ""
    print(f"sweep{arm}: {total} runs ({len(spec.points())} points x {len(spec.modes)} modes) "
          f"over {', '.join(spec.names)}; scheduler {scheduler}", file=sys.stderr)
    rows = run_sweep(spec, scheduler=scheduler, workers=args.workers,
                     progress=Progress(total, "sweep"), base=base)
    out = Path(args.out)
    print(f"wrote {write_csv(rows, spec, out / 'sweep.csv', estimate_names(base))}")
    if not args.no_plots:
        for path in plot(rows, spec, out):
            print(f"wrote {path}")
    print(summary(rows, spec))
    return 0


def setup_sweep(parser: argparse.ArgumentParser) -> None:
    from uw_arm_sim.experiment.sweep.parameters import DEFAULT_RANGES, PARAMETERS

    width = max(map(len, PARAMETERS))
    parser.formatter_class = argparse.RawDescriptionHelpFormatter
    parser.epilog = "parameters NAME (--grid, --range; a Monte Carlo over all: these ranges):\n" \
        + "\n".join(f"  {name:<{width}}  {text} (e.g. {low:g}:{high:g})"
                    for name, text in PARAMETERS.items()
                    for low, high in [DEFAULT_RANGES[name]])
    parser.add_argument("--spec", metavar="YAML", help="sweep spec file (keys of SweepSpec)")
    parser.add_argument("--grid", action="append", metavar="NAME=V1,V2,...",
                        help="grid values of a parameter (repeatable)")
    parser.add_argument("--range", action="append", metavar="NAME=LOW:HIGH",
                        help="Monte Carlo range of a parameter (repeatable)")
    parser.add_argument("--samples", type=int, help="Monte Carlo draws per grid point")
    parser.add_argument("--seed", type=int, help="Monte Carlo seed")
    parser.add_argument("--modes", nargs="+", metavar="MODE",
                        help="controller modes side by side (adaptive_robust baseline; also "
                        "adaptive, and true_model on a described arm)")
    parser.add_argument("--steps", type=int, help="steps per run (default: the scenario's)")
    parser.add_argument("--scenario", help="base scenario name or YAML (paper_case)")
    parser.add_argument("--batch-size", type=int, help="runs stepped in one call (256)")
    parser.add_argument("--scheduler", choices=("local", "dask"), default="local",
                        help="who runs the batches (%(default)s)")
    parser.add_argument("--dask", action="store_true",
                        help="same as --scheduler dask (a dask.distributed LocalCluster)")
    parser.add_argument("--workers", type=int, default=2, help="dask workers (%(default)s)")
    parser.add_argument("--out", default="sweep", help="directory for table and plots")
    parser.add_argument("--no-plots", action="store_true", help="write the table only")


def cmd_gains(args: argparse.Namespace) -> int:
    from uw_arm_controller import nlink
    from uw_arm_sim.experiment import arm_loop
    from uw_arm_sim.experiment.arm_scenario import arm_name_of, load_arm_scenario
    from uw_arm_sim.experiment.scenario import load_scenario, scenario_path

    path = scenario_path(args.scenario)
    if not arm_name_of(path):
        ctrl = load_scenario(path).controller
        print(f"the paper case's law (MODEL.md 5), its gains as given: K = {list(ctrl.K)} "
              f"1/s, K_D = {list(ctrl.K_D)} N m s/rad, Gamma = {list(ctrl.Gamma)}, "
              f"eps = {ctrl.eps:g} rad/s, V_f = {ctrl.fluid_speed_bound:g} m/s")
        return 0
    sc = load_arm_scenario(path)
    assert sc.controller is not None
    print(f"scenario {path.stem}, arm {sc.description.name!r} ({sc.description.dof} joints)")
    print(nlink.format_gains(sc.model, arm_loop.structure(sc), sc.controller,
                             sc.run.dt_ns / 1e9, per_parameter=args.per_parameter))
    return 0


def setup_gains(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scenario", metavar="SCENARIO",
                        help="shipped scenario name (config/<name>.yaml) or a YAML path")
    parser.add_argument("--per-parameter", action="store_true",
                        help="also list Gamma's gain of every estimated parameter")


def _labels(args: argparse.Namespace) -> list[str]:
    labels = args.label or [Path(bag).name for bag in args.bags]
    if len(labels) != len(args.bags):
        raise ValueError(f"{len(labels)} --label given for {len(args.bags)} bags")
    if len(set(labels)) != len(labels):
        raise ValueError(f"run labels must differ, got {labels}")
    return labels


def cmd_animate(args: argparse.Namespace) -> int:
    from uw_arm_sim.graph.progress import Progress
    from uw_arm_sim.viz.animation import animate

    bags = dict(zip(_labels(args), args.bags, strict=True))
    path = animate(bags, args.out, fps=args.fps, speed=args.speed, every=args.every,
                   overlay=args.overlay, allow_damaged=args.allow_damaged, dpi=args.dpi,
                   progress=lambda total: Progress(total, "animate", unit="frames"))
    print(f"wrote {path} ({path.stat().st_size / 1e6:.2f} MB)")
    return 0


def setup_animate(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("bags", nargs="+", metavar="BAG", help="bag directories, one per run")
    parser.add_argument("--out", required=True, help="the animation: FILE.gif or FILE.mp4")
    parser.add_argument("--label", nargs="+", metavar="NAME",
                        help="run names, one per BAG (default: bag names)")
    parser.add_argument("--fps", type=float, default=20.0, help="frames per video second "
                        "(%(default)s)")
    parser.add_argument("--speed", type=float, metavar="S",
                        help="sim seconds per video second (default 1)")
    parser.add_argument("--every", type=int, metavar="K",
                        help="a frame every K steps (in place of --speed)")
    parser.add_argument("--overlay", action="store_true",
                        help="all runs in one view (default: side by side)")
    parser.add_argument("--dpi", type=float, default=80.0, help="pixels per inch (%(default)s)")
    parser.add_argument("--allow-damaged", action="store_true", help=ALLOW_DAMAGED_HELP)


def cmd_live(args: argparse.Namespace) -> int:
    from uw_arm_sim.viz import live

    def started(server: object) -> None:
        print(f"uwarm live: serving {args.bag or 'the running graph'} to Foxglove on "
              f"ws://{live.HOST}:{server.port} (Open connection -> Foxglove WebSocket)",
              file=sys.stderr, flush=True)

    if args.bag:
        return live.serve_bag(args.bag, args.port, speed=args.speed, rate=args.rate,
                              loop=args.loop, allow_damaged=args.allow_damaged,
                              on_start=started)
    return live.serve_graph(args.port, args.ros_args, rate=args.rate, on_start=started)


def setup_live(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("bag", nargs="?", metavar="BAG",
                        help="a bag to play (default: the running graph)")
    parser.add_argument("--port", type=int, default=8765,
                        help="the WebSocket port on 127.0.0.1 (%(default)s)")
    parser.add_argument("--rate", type=float, default=30.0,
                        help="scenes per second of wall time, Hz (%(default)s)")
    parser.add_argument("--speed", type=float, default=1.0,
                        help="a bag's sim seconds per wall second (%(default)s)")
    parser.add_argument("--loop", action="store_true", help="play a bag again and again")
    parser.add_argument("--allow-damaged", action="store_true", help=ALLOW_DAMAGED_HELP)
    parser.add_argument("--ros-args", dest="ros_args", nargs=argparse.REMAINDER, default=[],
                        help="ROS arguments for the graph's reader (remaps, log level, ...)")


def cmd_describe(args: argparse.Namespace) -> int:
    from uw_arm_sim.model.describe import arm_table

    print(arm_table(args.arm))
    return 0


def setup_describe(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("arm", help="a shipped arm's name, an arm file, a URDF's "
                        "hydrodynamics file or a bare .urdf (as arm_description takes)")


Verb = tuple[str, Callable[[argparse.ArgumentParser], None], Callable[[argparse.Namespace], int]]

#: name -> (one-line help, parser setup, command)
VERBS: dict[str, Verb] = {
    "info": ("print what a bag holds, like ros2 bag info", setup_info, cmd_info),
    "plot": ("the paper's Figs. 3-8 and a summary table from bags", setup_plot, cmd_plot),
    "animate": ("the arm moving in the water, from bags, as a GIF or MP4", setup_animate,
                cmd_animate),
    "live": ("serve the running graph, or a bag, to the Foxglove app (WebSocket)",
             setup_live, cmd_live),
    "record": ("record the graph topics to a bag until Ctrl-C", setup_record, cmd_record),
    "sweep": ("grid or Monte Carlo sweep of the closed loop", setup_sweep, cmd_sweep),
    "topics": ("the live graph's topics, like ros2 topic list -t", setup_topics, cmd_topics),
    "echo": ("print a topic's messages, like ros2 topic echo", setup_echo, cmd_echo),
    "play": ("replay a bag with its timing, like ros2 bag play", setup_play, cmd_play),
    "repair": ("make a bag cut off by a kill readable again", setup_repair, cmd_repair),
    "describe": ("an arm as the plant runs it: segments, points, each value's source",
                 setup_describe, cmd_describe),
    "gains": ("the controller's gains for a scenario, per joint, and the loop budget they "
              "use (no graph started)", setup_gains, cmd_gains),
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
    except KeyboardInterrupt:  # Ctrl-C: stop, without a traceback
        print(f"uwarm {args.verb}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
