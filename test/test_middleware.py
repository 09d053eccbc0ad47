"""The Fast DDS profile the nodes load (uw_arm_sim.graph.middleware): who chooses it, and
that Fast DDS takes it and does what it is for.

What it is for: a writer's event thread should not wake for each sample it sends a
reader in another process. Two processes play a lockstep of ROUNDS rounds (a sample
out, its echo back); the writer counts the wake-ups of its Fast DDS event thread
(``dds.ev.*``, voluntary context switches in /proc) over them, once on Fast DDS's
defaults and once on the project's profile. Counts, not times.

And a reader that lost samples should get them again within a fraction of a second, not
at the default 3 s heartbeat: a reader acknowledges, as it asks for what it lost, only
when a heartbeat comes. So the writer, all acknowledged and idle, sends one sample and
times ``wait_for_all_acked``: one heartbeat period (the first heartbeat is armed by the
send), measured ACKS times on each configuration.
"""
from __future__ import annotations

import os
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest

from uw_arm_sim.graph import middleware
from uw_arm_sim.harness.lockstep import Graph
from uw_arm_sim.harness.processes import thread_stats

ROUNDS = 300
ACKS = 3  # single samples timed to their acknowledgement
PING, ECHO = "/uw_arm_test/ping", "/uw_arm_test/echo"


def test_the_project_profile_is_chosen_unless_the_user_chose():
    env: dict[str, str] = {middleware.RANGE: "SUBNET"}
    assert "project's" in middleware.choose_profile(env)
    assert env == {"FASTRTPS_DEFAULT_PROFILES_FILE": str(middleware.PROFILE),
                   middleware.RANGE: "SUBNET", middleware.BUILTIN: "UDPv4"}
    assert middleware.PROFILE.is_file() and middleware.UDP_PROFILE.is_file()
    for name in middleware.PROFILE_VARIABLES:
        mine = {name: "/home/me/my_profile.xml"}
        assert "/home/me/my_profile.xml" in middleware.choose_profile(mine)
        assert mine == {name: "/home/me/my_profile.xml"}, "the user's file is left alone"
    off = {middleware.SWITCH: "off"}
    assert "defaults" in middleware.choose_profile(off)
    assert off == {middleware.SWITCH: "off"}, "off sets no profile"


def test_the_transport_is_udpv4_alone_unless_the_user_chose():
    """Under LOCALHOST rmw_fastrtps adds shared memory whatever a profile says, so the
    process takes the localhost-over-UDPv4 profile and the range under which rmw leaves
    it alone; under SUBNET (or no range) Fast DDS's own variable. The user's transports,
    static peers, other ranges and UWARM_FASTDDS_TRANSPORT=shm are left alone."""
    local = {middleware.RANGE: "LOCALHOST"}
    assert "UDPv4 alone" in middleware.choose_profile(local)
    assert local == {middleware.RANGE: "SYSTEM_DEFAULT",
                     "FASTRTPS_DEFAULT_PROFILES_FILE": str(middleware.UDP_PROFILE)}
    unset: dict[str, str] = {}
    middleware.choose_profile(unset)
    assert unset[middleware.BUILTIN] == "UDPv4" and middleware.RANGE not in unset
    kept = [{middleware.RANGE: "LOCALHOST", middleware.TRANSPORT: "shm"},
            {middleware.RANGE: "LOCALHOST", middleware.BUILTIN: "SHM"},
            {middleware.RANGE: "LOCALHOST", middleware.PEERS: "10.0.0.2"},
            {middleware.RANGE: "OFF"}]
    for env in kept:
        given = dict(env)
        middleware.choose_profile(env)
        assert env == given | {"FASTRTPS_DEFAULT_PROFILES_FILE": str(middleware.PROFILE)}
    with pytest.raises(ValueError, match="UWARM_FASTDDS_TRANSPORT='tcp': expected udp or shm"):
        middleware.choose_profile({middleware.TRANSPORT: "tcp"})
    # The UDP profile sets the writers as the other one does
    writer = middleware.PROFILE.read_text()
    writer = writer[writer.index("<data_writer"):writer.index("</data_writer>")]
    assert writer in middleware.UDP_PROFILE.read_text()


def test_replaced_shm_ports_names_a_port_mapped_from_a_removed_file_made_again(tmp_path):
    """As the held recorder's maps showed: its port's file removed (mapped "(deleted)")
    and made again by a sender (another inode under the same name). Nothing else."""
    for name in ("fastrtps_port30411", "fastrtps_febe887647403b2e", "fastdds_port7411",
                 "fastrtps_port30411_el"):
        (tmp_path / name).write_bytes(b"")

    def line(name: str, inode: int, deleted: bool = True) -> str:
        return (f"7f0000000000-7f0000100000 rw-s 00000000 00:1a {inode}    "
                f"{tmp_path / name}{' (deleted)' if deleted else ''}")

    def ino(name: str) -> int:
        return (tmp_path / name).stat().st_ino

    maps = "\n".join([
        "55d0c0000000-55d0c0021000 rw-p 00000000 00:00 0 ",  # anonymous
        line("fastrtps_port30411", ino("fastrtps_port30411") + 1),  # made again: named
        line("fastrtps_port30411", ino("fastrtps_port30411") + 1),  # once
        line("fastdds_port7411", ino("fastdds_port7411") + 7),  # Fast DDS 3's name
        line("fastrtps_port30411", ino("fastrtps_port30411"), deleted=False),  # the new one
        line("fastrtps_port7000", 12345),  # removed, not made again
        line("fastrtps_febe887647403b2e", 12345),  # a writer's segment, not a port
        line("fastrtps_port30411_el", 12345),  # a port's lock file
    ])
    assert middleware.replaced_shm_ports(maps, tmp_path) == ["fastrtps_port30411",
                                                              "fastdds_port7411"]
    assert middleware.replaced_shm_ports(maps, tmp_path / "elsewhere") == []
    # This process's own maps (rclpy loaded, no port made again under it).
    assert middleware.replaced_shm_ports() == []


@pytest.mark.process
def test_every_node_of_the_graph_loads_the_profile_and_says_so(tmp_path, ros_env):
    """... the localhost-over-UDPv4 one under LOCALHOST discovery (the tests'): no
    process of the graph maps a shared-memory file of Fast DDS's, and the test's own
    process (rmw's shared memory and UDPv4) still hears them."""
    env = {k: v for k, v in ros_env.items() if k not in middleware.PROFILE_VARIABLES}
    assert env[middleware.RANGE] == "LOCALHOST"
    with Graph(tmp_path / "bag", "adaptive_robust", env, steps=20) as graph:
        graph.procs["plant"].wait(timeout=120)
        maps = {node: Path(f"/proc/{graph.procs[node].pid}/maps").read_text()
                for node in graph.nodes if node != "plant"}  # still running
        status = graph.finish(timeout=120)
        assert status == dict.fromkeys(graph.nodes, 0), graph.logs_tail(40)
        for node in graph.nodes:
            assert re.search(r"middleware profile: the project's \S+/fastdds_localhost_udp"
                             r"\.xml \(localhost discovery, UDPv4 alone", graph.log(node)), \
                f"{node}:\n{graph.log(node)}"
        for node, text in maps.items():
            assert middleware.shm_mappings(text) == [], node
            assert "libfastrtps" in text, node  # the maps of the node's own process


def writer_figures(env: dict[str, str], profile: bool) -> tuple[float, list[float], str]:
    """(event-thread wake-ups of the writer per round, the single samples' times to their
    acknowledgement in s, both processes' stderr) of one run of the writer and its echo."""
    env = {k: v for k, v in env.items() if k not in middleware.PROFILE_VARIABLES}
    env[middleware.SWITCH] = "on" if profile else "off"
    # rmw's transports on both sides (Fast DDS's defaults run on them): what is compared
    # is the writers' settings alone, not UDPv4 against shared memory
    env[middleware.TRANSPORT] = "shm"
    me = [sys.executable, __file__]
    echo = subprocess.Popen([*me, "echo"], env=env, stderr=subprocess.PIPE, text=True)
    try:
        out = subprocess.run([*me, "writer"], env=env, capture_output=True, text=True,
                             timeout=120)
    finally:
        echo.terminate()
        _, echo_err = echo.communicate(timeout=30)
    assert out.returncode == 0, out.stdout + out.stderr
    found = re.search(r"wakeups_per_round ([\d.]+)", out.stdout)
    acks = re.search(r"ack_s ([\d. ]+)", out.stdout)
    assert found and acks, out.stdout
    return (float(found.group(1)), [float(s) for s in acks.group(1).split()],
            out.stderr + echo_err)


@pytest.mark.process
def test_fast_dds_takes_the_profile_its_event_thread_wakes_less_and_it_heartbeats_at_0_1_s(
        ros_env):
    default, default_acks, _ = writer_figures(ros_env, profile=False)
    project, project_acks, project_err = writer_figures(ros_env, profile=True)
    # On the defaults the NACK-suppression timer (0 s) fires for every sample sent: at
    # least one wake-up a round. On the profile's 10 ms it stays armed over the rounds
    # that follow (about 3 a millisecond here; the margin allows rounds 10x as slow). A
    # profile Fast DDS refuses (its XMLPARSER errors in stderr) leaves the defaults.
    assert default >= 0.9, f"{default} wake-ups a round on Fast DDS's defaults"
    assert project <= 0.5 * default, \
        f"{project} a round on the profile, {default} without; stderr:\n{project_err}"
    # A heartbeat every 3 s on the defaults, every 0.1 s on the profile; the bounds leave
    # room for a loaded machine on both sides.
    assert min(default_acks) >= 1.5, f"acknowledged after {default_acks} s on the defaults"
    assert max(project_acks) <= 1.0, \
        f"acknowledged after {project_acks} s on the profile; stderr:\n{project_err}"


# -- the two processes (run as ``python test_middleware.py writer|echo``) -------------------


def event_thread_wakeups() -> int:
    """Voluntary context switches of this process's Fast DDS event threads."""
    return thread_stats(os.getpid()).get("dds.ev", (0.0, 0, 0))[1]


def role_main(role: str) -> int:
    middleware.choose_profile()  # as run_node does, before rclpy.init
    import rclpy
    from rclpy.duration import Duration
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from std_msgs.msg import Float64MultiArray

    from uw_arm_sim.graph.qos import graph_qos

    rclpy.init()
    node = rclpy.create_node(f"middleware_{role}")
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    out_topic, in_topic = (PING, ECHO) if role == "writer" else (ECHO, PING)
    pub = node.create_publisher(Float64MultiArray, out_topic, graph_qos())
    got: list[float] = []  # the first entries of the samples taken
    node.create_subscription(Float64MultiArray, in_topic, lambda m: got.append(m.data[0]),
                             graph_qos())
    try:
        if role == "echo":
            try:
                while rclpy.ok():
                    executor.spin_once(timeout_sec=0.1)
                    while got:
                        pub.publish(Float64MultiArray(data=[got.pop(0), 2.0, 3.0]))
            except ExternalShutdownException:  # the test's SIGTERM
                pass
            return 0
        # Samples -1, -2, ... until one comes back: the echo's writer has matched too.
        deadline = time.monotonic() + 60.0
        k = 0
        while not got:
            if time.monotonic() > deadline:
                print("no echo within 60 s")
                return 1
            if pub.get_subscription_count() >= 1:
                k -= 1
                pub.publish(Float64MultiArray(data=[float(k), 2.0, 3.0]))
            executor.spin_once(timeout_sec=0.05)
        before = event_thread_wakeups()
        deadline = time.monotonic() + 60.0
        for k in range(ROUNDS):
            pub.publish(Float64MultiArray(data=[float(k), 2.0, 3.0]))
            while float(k) not in got:  # echoes of the warm-up may still come first
                if time.monotonic() > deadline:
                    print(f"no echo of round {k} within 60 s")
                    return 1
                executor.spin_once(timeout_sec=0.1)
        print(f"wakeups_per_round {(event_thread_wakeups() - before) / ROUNDS:.3f}")
        # Single samples, each sent with everything before it acknowledged.
        acked_after = []
        for k in range(ACKS):
            if not pub.wait_for_all_acked(Duration(seconds=30.0)):
                print("the rounds were not acknowledged within 30 s")
                return 1
            sent = time.monotonic()
            pub.publish(Float64MultiArray(data=[-1.0e6 - k, 2.0, 3.0]))
            if not pub.wait_for_all_acked(Duration(seconds=30.0)):
                print(f"single sample {k} not acknowledged within 30 s")
                return 1
            acked_after.append(time.monotonic() - sent)
        print("ack_s " + " ".join(f"{s:.3f}" for s in acked_after))
        return 0
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    sys.exit(role_main(sys.argv[1]))
