"""The plant in real-time timing: lateness of its 1 kHz schedule, with the recorder on.

    .venv/bin/python benchmarks/realtime.py [--seconds 60] [--rate 1.0] [--runs 3]
    .venv/bin/python benchmarks/realtime.py --neighbours 0 1 2 [--seconds 60] [--runs 3]

Starts recorder, ocean, controller and plant (timing:=realtime) as processes on
a private ROS domain, runs --seconds of sim time, and prints the plant's lateness
percentiles and its share of late steps (a step is late when it began after the
next step's deadline; after an overrun the plant skips the slots it missed, which are
counted too), min/median/max over --runs runs of each configuration, in
alternation: the defaults (the baseline) and the real-time options of
uw_arm_sim.graph.realtime (the plant and the ocean on CPU 0, the plant's node thread
at SCHED_FIFO 80 and its Fast DDS receive and event threads at SCHED_FIFO 1; the controller and the
recorder on CPU 1, the controller's node thread at SCHED_FIFO 70, its receive and event
threads at SCHED_FIFO 1; the recorder at the normal priority, nice 0, the only copy of the
run: it may lag and catch up, never fall a reader's depth behind; the cyclic GC off after
start-up).
The split balances the CPU each needs a step (benchmarks/lockstep.py: plant ~0.52 ms,
ocean, controller and recorder ~0.36-0.38 ms each): three on one CPU would need more
than its 1 ms a step.
Target (issue 14): p99 under 1 ms, under 1 % late (aim: 0.5 ms, 0.1 %).

Beside them, in the same alternation, the baseline the machine allows: a bare loop in
a process of its own with the plant's real-time options (CPU 0, SCHED_FIFO 80, GC off)
that does nothing but keep the plant's schedule (its Pacer: sleep until the deadline,
skip the slots an overrun missed), for as many steps; and for every run the CPU time the
hypervisor took from this machine (steal, /proc/stat), which no option here can give back.

With --composed, the four nodes in one process (``composed``) run in the same
alternation, with their own options (COMPOSED_OPTIONS).

Each run is also checked for a stable loop: the plant finished every step (exit 0; 4 when
a joint passed max_joint_speed, the plant's own test of divergence), and from the bag, the
share of steps the controller answered, the steps under the brake, and the largest joint
tracking error |q - qd| beside that of the lockstep reference
(experiment.closed_loop.simulate, the same steps); from the plant's report, the steps
under the safe action because no command had answered a state within max_command_age
steps, and those that held an older command within it; from the bag's metadata, the
plant's messages the recorder lost (each of its four topics has one a step).

With --neighbours N..., the real-time options run under N CPU-bound neighbours each (a
busy loop per neighbour, a process of its own at the normal priority, unpinned, as
``stress --cpu N`` runs them), beside the same with stale commands held as before
(max_command_age 50, what the former 0.05 s command timeout allowed), in alternation.
"""
from __future__ import annotations

import argparse
import json
import os
import re
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

LIB = Path(sys.prefix) / "lib" / "uw_arm"
PARAMS = Path(__file__).resolve().parent.parent / "config" / "paper_case.yaml"
LATENESS = re.compile(r"lateness p50 ([\d.]+) ms, p99 ([\d.]+) ms, max ([\d.]+) ms; "
                      r"(\d+) late steps \(([\d.]+) %\); (\d+) slots missed after overruns "
                      r"and skipped \(the schedule slipped \d+ ms\), ([\d.]+) % of slots late "
                      r"or missed")
COMMANDS = re.compile(r"(\d+) steps under the safe action .*?, (\d+) held a command .*?, "
                      r"(\d+) applied their own state's")
#: the plant's topics, one message a step each: what the recorder must not lose
PLANT_TOPICS = ("/joint_states", "/clock", "/plant/hydro_points", "/plant/actual_parameters")
#: commands held as before this bound: 50 steps, the former command_timeout of 0.05 s
HELD_AS_BEFORE = ("max_command_age:=50",)


RT_OPTIONS = {"UWARM_CPUS_PLANT": "0", "UWARM_FIFO_PLANT": "80",
              "UWARM_FIFO_MIDDLEWARE_PLANT": "1",
              "UWARM_CPUS_OCEAN": "0", "UWARM_CPUS_CONTROLLER": "1",
              "UWARM_FIFO_CONTROLLER": "70", "UWARM_FIFO_MIDDLEWARE_CONTROLLER": "1",
              "UWARM_CPUS_RECORDER": "1", "UWARM_NICE_RECORDER": "-10", "UWARM_GC": "off"}
#: composed's: every thread of its process on CPU 0 (CPU 1 left to the rest of the
#: machine), its one node thread at the plant's SCHED_FIFO 80, the GC off
COMPOSED_OPTIONS = {"UWARM_CPUS_COMPOSED": "0", "UWARM_FIFO_COMPOSED": "80", "UWARM_GC": "off"}


def stability(bag: Path) -> tuple[float, ...]:
    """(answered %, braked %, max |q - qd| in rad, fresh %, lost, ocean %) of a real-time
    run's bag.

    fresh: the steps whose applied torque is the command that answered the state the
    step started from (the rest applied an older one, held). lost: the plant's states
    the bag lacks (a recorder that fell a writer's history behind). ocean: the ocean's
    answers in the bag per state (short of 100: an ocean that fell behind, and steps
    that took the last water velocity it sent).
    """
    from uw_arm_sim.bag import bagio
    from uw_arm_sim.plant.supervision import SupervisionParams, safe_torque

    run = bagio.bag_arrays(bag)
    k = np.rint(run["t"] / 1e-3).astype(np.int64)
    lost = int(k[-1]) + 1 - k.size if k.size else 0
    answered = np.rint(run["t_desired"] / 1e-3).astype(np.int64)
    lost = max(lost, int(answered.max(initial=0)) + 1 - k.size)
    if lost:  # the states must be every step's to be compared
        return (*[float("nan")] * 4, float(lost), float("nan"))
    error = np.max(np.abs(run["q"][answered] - run["qd"]))
    moving = np.any(run["dq"][:-1] != 0.0, axis=1)  # at rest, no torque is no brake
    braking = safe_torque(run["dq"][:-1], SupervisionParams())  # the plant's default brake
    brake = moving & np.all(np.abs(run["effort"][1:] - braking) < 1e-12, axis=1)
    command = np.full((k.size, run["commands"].shape[1]), np.nan)
    command[answered] = run["commands"]
    fresh = np.all(run["effort"][1:] == command[:-1], axis=1)
    return (100 * answered.size / k.size, 100 * np.mean(brake), float(error),
            100 * np.mean(fresh), 0.0, 100 * len(run["current"]) / k.size)


def reference_error(steps: int) -> float:
    """max |q - qd| (rad) of the lockstep reference over the same steps."""
    from uw_arm_sim.experiment.closed_loop import simulate
    from uw_arm_sim.experiment.scenario import Scenario
    from uw_arm_sim.model.config import RunParams

    ref = simulate(Scenario(run=RunParams(steps=steps)))
    return float(np.max(np.abs(ref["q"] - ref["qd"])))


def delayed_loop(delay: int, steps: int) -> str:
    """The reference loop with every command applied ``delay`` steps late (what a
    real-time plant does while its commands come late): max |q - qd|, or where it
    diverged."""
    from collections import deque

    from uw_arm_controller import law
    from uw_arm_sim.experiment.closed_loop import fluid_at, initial_state
    from uw_arm_sim.experiment.scenario import Scenario
    from uw_arm_sim.model import paper_arm
    from uw_arm_sim.model.config import RunParams
    from uw_arm_sim.plant.supervision import SupervisionParams
    from uw_ocean_env import ocean

    sc = Scenario(run=RunParams(steps=steps))
    max_speed = SupervisionParams().max_joint_speed  # where the plant calls it diverged
    dt = sc.run.dt_ns / 1e9
    x, a_hat = initial_state(sc), np.asarray(sc.controller.a_hat0, dtype=np.float64)
    water = ocean.CurrentProcess(sc.ocean, ())
    sent = deque([np.zeros(2)] * delay, maxlen=delay + 1)
    error = 0.0
    for k in range(steps + 1):
        t = k * dt
        if k > 0:
            water.advance(dt)
        q, dq = x[:2], x[2:]
        if np.max(np.abs(dq)) > max_speed:
            return f"diverged at {t:.3f} s"
        current, wave = fluid_at(paper_arm.hydro_points(q, sc.arm), t, sc.ocean,
                                 water.value())
        tau, a_hat_next = law.step(a_hat, t, q, dq, dt, sc.controller)
        error = max(error, float(np.max(np.abs(q - law.desired_trajectory(t)[0]))))
        sent.append(tau)
        x, a_hat = paper_arm.step(x, sent[0], current + wave, dt, sc.arm), a_hat_next
    return f"max |q - qd| {error:.4f} rad"


def lost_messages(bag: Path, steps: int) -> float:
    """The plant's messages the bag lacks (PLANT_TOPICS, one a step each), from its
    metadata; nan for a bag with no metadata (a recorder that did not close it)."""
    from ruamel.yaml import YAML

    try:
        info = YAML(typ="safe").load((bag / "metadata.yaml").read_text())
    except OSError:
        return float("nan")
    counts = {e["topic_metadata"]["name"]: int(e["message_count"])
              for e in info["rosbag2_bagfile_information"]["topics_with_message_count"]}
    return float(sum(steps + 1 - counts.get(topic, 0) for topic in PLANT_TOPICS))


def busy_neighbours(n: int) -> list[subprocess.Popen]:
    """n CPU-bound processes, normal priority, unpinned (as ``stress --cpu n``)."""
    return [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(n)]


def run_once(seconds: float, rate: float, extra: dict[str, str],
             recorder_params: tuple[str, ...] = (), composed: bool = False,
             plant_extra: tuple[str, ...] = (), neighbours: int = 0) -> tuple[float, ...]:
    """(p50, p99, max) lateness in ms, late steps and their share in %, missed slots and
    the share of slots late or missed in %, then :func:`stability`'s six, the plant's
    exit status, and the steal over the run in %, then the steps under the safe action
    and those that held an older command (% of steps, the plant's report) and the plant's
    messages the recorder lost, of one run. ``recorder_params``, ``plant_extra``: the
    recorder's and the plant's ("name:=value"); ``composed``: the four nodes in one
    process; ``neighbours``: busy loops running meanwhile."""
    busy = busy_neighbours(neighbours)
    try:
        return _run_once(seconds, rate, extra, recorder_params, composed, plant_extra)
    finally:
        for proc in busy:
            proc.kill()
            proc.wait()


def _run_once(seconds: float, rate: float, extra: dict[str, str],
              recorder_params: tuple[str, ...], composed: bool,
              plant_extra: tuple[str, ...]) -> tuple[float, ...]:
    env = {**os.environ, "ROS_DOMAIN_ID": os.environ.get("ROS_DOMAIN_ID", "97"),
           "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST", **extra}
    steps = round(seconds * 1000)
    common = ["--ros-args", "--params-file", str(PARAMS)]
    # The plant's own max_joint_speed judges divergence (it stops the run, status 4).
    plant_params = ["-p", "plant:timing:=realtime", "-p", f"plant:real_time_factor:={rate}",
                    "-p", f"plant:steps:={steps}",
                    *[a for p in plant_extra for a in ("-p", f"plant:{p}")]]
    recorder_args = [a for p in recorder_params for a in ("-p", f"recorder:{p}")]
    before, start = steal_ticks(), time.monotonic()
    with tempfile.TemporaryDirectory() as tmp:
        bag_arg = f"recorder:bag_path:={Path(tmp) / 'bag'}"
        if composed:
            plant = subprocess.run(
                [LIB / "composed", *common, "-p", bag_arg, *recorder_args, *plant_params],
                env=env, capture_output=True, text=True, timeout=3 * seconds / rate + 120)
            return _result(plant, Path(tmp) / "bag", before, start, steps)
        procs = [
            subprocess.Popen([LIB / "recorder", "--ros-args", "-p", bag_arg, *recorder_args],
                             env=env),
            # As run.sh starts them: answers matched by the recorder too before the first
            # (else its first answers may be missing from the bag, and the controller's
            # commands paired with the wrong states).
            subprocess.Popen([LIB / "ocean", *common, "-p", "ocean:min_subscriptions:=2"],
                             env=env),
            subprocess.Popen([LIB / "controller", *common,
                              "-p", "controller:min_subscriptions:=2"], env=env),
        ]
        plant = subprocess.run(
            [LIB / "plant", *common, *plant_params, "-p", "plant:min_subscriptions:=2"],
            env=env, capture_output=True, text=True, timeout=3 * seconds / rate + 120)
        for proc in procs:
            proc.send_signal(signal.SIGINT)
        for proc in procs:
            proc.wait(timeout=120)
        return _result(plant, Path(tmp) / "bag", before, start, steps)


def _result(plant: subprocess.CompletedProcess, bag: Path, steal_before: int,
            start: float, steps: int) -> tuple[float, ...]:
    """run_once's figures from the plant's output and the bag."""
    found = LATENESS.search(plant.stderr)
    if not found:
        print(plant.stderr, file=sys.stderr)
        raise RuntimeError(f"the plant exited {plant.returncode} and printed no lateness")
    if plant.returncode != 0:  # diverged (4): an unstable loop, reported as such
        print(plant.stderr, file=sys.stderr)
    for line in plant.stderr.splitlines():  # what the plant reported at the end
        if any(word in line for word in ("lateness p50", "commands: ", "finished at")):
            print(f"    plant: {line}", file=sys.stderr)
    steal = steal_pct(steal_ticks() - steal_before, time.monotonic() - start)
    counted = COMMANDS.search(plant.stderr)
    safe, held, fresh = (int(v) for v in counted.groups()) if counted else (0, 0, 0)
    taken = max(1, safe + held + fresh)
    # A diverged run stopped early: its bag is short by the steps not taken, not lost.
    lost = lost_messages(bag, steps) if plant.returncode == 0 else float("nan")
    return (*(float(v) for v in found.groups()), *stability(bag), float(plant.returncode),
            steal, 100 * safe / taken, 100 * held / taken, lost)


def steal_ticks() -> int:
    """The CPU time the hypervisor has taken from this machine so far, in USER_HZ ticks
    (/proc/stat, steal; 0 where not reported)."""
    try:
        with open("/proc/stat") as stat:
            fields = stat.readline().split()
        return int(fields[8]) if len(fields) > 8 else 0
    except OSError:
        return 0


def steal_pct(ticks: int, wall_s: float) -> float:
    """``ticks`` of steal over ``wall_s`` as a share of every CPU's time, %."""
    return 100.0 * ticks / (os.sysconf("SC_CLK_TCK") * wall_s * (os.cpu_count() or 1))


def bare_loop(steps: int, period: float) -> dict[str, float]:
    """In this process: the plant's real-time options (RT_OPTIONS, as the plant), then
    ``steps`` slots of the plant's schedule with nothing to do in them; Pacer.summary()."""
    from uw_arm_sim.graph import realtime
    from uw_arm_sim.plant.pacing import Pacer

    # As the plant's process: CPU 0, SCHED_FIFO 80, and (UWARM_GC=off) the GC frozen, off.
    realtime.apply("plant", lambda line: print(line, file=sys.stderr), RT_OPTIONS)
    pacer = Pacer(period, time.monotonic())
    for k in range(1, steps + 1):
        left = pacer.deadline(k) - time.monotonic()
        if left > 0:
            time.sleep(left)
        pacer.record(k, time.monotonic())
    return pacer.summary()


def run_bare(seconds: float, rate: float) -> tuple[float, ...]:
    """:func:`bare_loop` in a process of its own: (p50, p99, max) ms, late steps and their
    share %, missed slots, the share of slots late or missed %, then steal %."""
    steps = round(seconds * 1000)
    before, start = steal_ticks(), time.monotonic()
    out = subprocess.run([sys.executable, __file__, "--bare-loop", str(steps),
                          str(1e-3 / rate)], capture_output=True, text=True, check=True,
                         timeout=3 * seconds / rate + 60)
    summary = json.loads(out.stdout)
    return (*(float(summary[key]) for key in ("p50_ms", "p99_ms", "max_ms", "late",
                                              "late_pct", "missed", "late_or_missed_pct")),
            steal_pct(steal_ticks() - before, time.monotonic() - start))


def spread(runs: list[tuple[float, ...]], i: int) -> str:
    values = sorted(r[i] for r in runs)
    return f"{values[0]:.3f} / {statistics.median(values):.3f} / {values[-1]:.3f}"


def pairs(runs: list[tuple[float, ...]], steal: int, late: int) -> str:
    """Each run's (steal, late) fields, in the order run: how the lateness follows steal."""
    return ", ".join(f"{r[steal]:.1f} -> {r[late]:.2f}" for r in runs)


def ratio(runs: list[tuple[float, ...]], base: list[tuple[float, ...]], i: int) -> str:
    """The median of field i of ``runs`` over that of ``base``."""
    below = statistics.median(r[i] for r in base)
    above = statistics.median(r[i] for r in runs)
    return f"{above / below:.2f}" if below > 0 else "n/a (baseline 0)"


def under_load(seconds: float, rate: float, runs: int, neighbours: list[int]) -> int:
    """The real-time options under each count of busy neighbours, the bound on a
    command's age beside commands held as before, in alternation; one table."""
    variants = {"bound (max_command_age 2)": (), "held as before (50)": HELD_AS_BEFORE}
    results: dict[tuple[int, str], list[tuple[float, ...]]] = {
        (n, v): [] for n in neighbours for v in variants}
    for _ in range(runs):
        for n in neighbours:
            for name, plant_extra in variants.items():
                results[n, name].append(run_once(seconds, rate, RT_OPTIONS,
                                                 plant_extra=plant_extra, neighbours=n))
    steps = round(seconds * 1000)
    print(f"real-time plant at {rate:g}x, {steps} steps of 1 ms, recorder on, the real-time "
          f"options, {runs} runs each (min / median / max); load average after: "
          + ", ".join(f"{v:.1f}" for v in os.getloadavg()))
    print("| neighbours | commands | finished (not diverged) | slots late or missed % | "
          "steps under the safe action % | held 1-2 steps % | messages lost | "
          "max abs(q - qd) rad | steal % |")
    print("|---|---|---|---|---|---|---|---|---|")
    for (n, name), rs in results.items():
        finished = sum(1 for r in rs if r[13] == 0)
        print(f"| {n} | {name} | {finished} of {len(rs)} | {spread(rs, 6)} | "
              f"{spread(rs, 15)} | {spread(rs, 16)} | {spread(rs, 17)} | {spread(rs, 9)} | "
              f"{spread(rs, 14)} |")
    print(f"lockstep reference, same steps: max abs(q - qd) {reference_error(steps):.3f} rad")
    from uw_arm_sim.experiment.delay_margin import spectral_radii
    from uw_arm_sim.experiment.scenario import Scenario

    worst = spectral_radii(Scenario(), range(6)).max(axis=0)
    print("the paper loop linearized along its reference, every command d steps late: "
          "largest spectral radius " + ", ".join(f"d={d}: {r:.4f}" for d, r in
                                                  enumerate(worst)))
    for delay in range(6):
        print(f"  the reference loop, every command {delay} steps late, 3,000 steps: "
              f"{delayed_loop(delay, 3000)}")
    print("  options: " + ", ".join(f"{k}={v}" for k, v in RT_OPTIONS.items()))
    return 0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=60.0, help="sim time to run")
    parser.add_argument("--rate", type=float, default=1.0, help="real-time factor")
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--recorder-per-message", action="store_true",
                        help="also run the real-time options with the recorder taking each "
                        "message as it comes (take_period_s 0) instead of in turns")
    parser.add_argument("--middleware-other", action="store_true",
                        help="also run the real-time options with the plant's Fast DDS "
                        "threads left SCHED_OTHER (no UWARM_FIFO_MIDDLEWARE_PLANT)")
    parser.add_argument("--composed", action="store_true",
                        help="also run the four nodes in one process (composed) with its "
                        "real-time options (COMPOSED_OPTIONS)")
    parser.add_argument("--neighbours", type=int, nargs="+", metavar="N",
                        help="instead: the real-time options (and, beside them, stale "
                        "commands held as before) under N busy-loop neighbours, each N given")
    parser.add_argument("--bare-loop", nargs=2, metavar=("STEPS", "PERIOD_S"),
                        help=argparse.SUPPRESS)  # the baseline's own process
    args = parser.parse_args()
    if args.bare_loop:
        print(json.dumps(bare_loop(int(args.bare_loop[0]), float(args.bare_loop[1]))))
        return 0
    if args.neighbours:
        return under_load(args.seconds, args.rate, args.runs, args.neighbours)
    configs = {"defaults (baseline)": ({}, (), False),
               "real-time options": (RT_OPTIONS, (), False)}
    if args.recorder_per_message:
        configs["real-time options, recorder woken per message"] = (
            RT_OPTIONS, ("take_period_s:=0.0",), False)
    if args.middleware_other:
        configs["real-time options, the plant's middleware SCHED_OTHER"] = (
            {k: v for k, v in RT_OPTIONS.items() if k != "UWARM_FIFO_MIDDLEWARE_PLANT"}, (),
            False)
    if args.composed:
        configs["composed (one process), its real-time options"] = (COMPOSED_OPTIONS, (), True)
    results: dict[str, list[tuple[float, ...]]] = {name: [] for name in configs}
    bare: list[tuple[float, ...]] = []
    for _ in range(args.runs):
        for name, (extra, recorder_params, composed) in configs.items():
            results[name].append(run_once(args.seconds, args.rate, extra, recorder_params,
                                          composed))
        bare.append(run_bare(args.seconds, args.rate))
    print(f"real-time plant at {args.rate:g}x, {round(args.seconds * 1000)} steps of 1 ms, "
          f"recorder on, {args.runs} runs each; load average after: "
          + ", ".join(f"{v:.1f}" for v in os.getloadavg()))
    for name, runs in results.items():
        print(f"  {name} (min / median / max):")
        print(f"    lateness p50 {spread(runs, 0)} ms, p99 {spread(runs, 1)} ms, "
              f"max {spread(runs, 2)} ms")
        print(f"    late steps {spread(runs, 4)} %; slots missed and skipped {spread(runs, 5)}"
              f", late or missed {spread(runs, 6)} % of slots")
        finished = sum(1 for r in runs if r[13] == 0)
        print(f"    stable: {finished} of {len(runs)} runs finished every step (the others "
              f"diverged); steps answered {spread(runs, 7)} %, braked {spread(runs, 8)} %, "
              f"max |q - qd| {spread(runs, 9)} rad")
        print(f"    steps that applied the command answering their own state (not an older "
              f"one, held) {spread(runs, 10)} %; states missing from the bag "
              f"{spread(runs, 11)}; ocean answers in the bag {spread(runs, 12)} % of states")
        print(f"    steal (CPU time the hypervisor took) {spread(runs, 14)} %; each run's "
              f"steal and slots late or missed: {pairs(runs, 14, 6)} %")
    print("  baseline: the plant's schedule alone, nothing in its slots, same options "
          "(CPU 0, SCHED_FIFO 80, GC off), own process (min / median / max):")
    print(f"    lateness p50 {spread(bare, 0)} ms, p99 {spread(bare, 1)} ms, "
          f"max {spread(bare, 2)} ms")
    print(f"    late steps {spread(bare, 4)} %; slots missed and skipped {spread(bare, 5)}, "
          f"late or missed {spread(bare, 6)} % of slots; steal {spread(bare, 7)} %")
    print(f"    each run's steal and slots late or missed: {pairs(bare, 7, 6)} %")
    options = results["real-time options"]
    print("  ratio real-time options / baseline, medians: p99 "
          f"{ratio(options, bare, 1)}, late steps {ratio(options, bare, 4)}, "
          f"late or missed {ratio(options, bare, 6)}")
    print(f"  lockstep reference, same steps: max |q - qd| "
          f"{reference_error(round(args.seconds * 1000)):.3f} rad")
    for delay in range(6):
        print(f"  the reference loop, every command {delay} steps late, 3,000 steps: "
              f"{delayed_loop(delay, 3000)}")
    print("  target: p99 < 1 ms and < 1 % late (aim: 0.5 ms, 0.1 %); judged here on the "
          "slots late or missed")
    print("  options: " + ", ".join(f"{k}={v}" for k, v in RT_OPTIONS.items()))
    if args.composed:
        print("  composed's options: " + ", ".join(f"{k}={v}" for k, v in
                                                  COMPOSED_OPTIONS.items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
