"""The time-varying current: a first-order Gauss-Markov process (MODEL.md 8, issue 4 point 5).

u_{k+1} = mean + e^{-dt/tau} (u_k - mean) + sigma sqrt(1 - e^{-2 dt/tau}) w_k, w_k standard
normal, the speed clipped; steady (the paper case, bit for bit) when tau = 0 or sigma = 0.
The statistical checks draw seeded paths, so they are deterministic; each tolerance is
five standard errors of its estimator.
"""
from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64MultiArray

from uw_arm_sim.bag import bagio
from uw_arm_sim.experiment.closed_loop import simulate
from uw_arm_sim.experiment.scenario import Scenario, load_scenario
from uw_arm_sim.graph import convert, topics
from uw_arm_sim.harness.processes import interrupt
from uw_ocean_env import ocean

CONFIG = Path(__file__).resolve().parent.parent / "config"
GM_PARAMS = CONFIG / "gauss_markov_current.yaml"
MEAN = np.array([0.5, 0.0, 0.0])
#: tau_c 2 s, sigma 0.1 m/s, a clip far away (never active): the pure process.
FREE = ocean.OceanParams(current_time_constant=2.0, current_sigma=0.1, current_max_speed=10.0,
                         current_seed=3)


def _stationary_paths(p: ocean.OceanParams, n_paths: int, steps: int, dt: float,
                      seed: int) -> np.ndarray:
    """Paths started in the stationary law, (steps + 1, n_paths, 3), by current_next."""
    rng = np.random.default_rng(seed)
    sigma = float(p.current_sigma)
    u = MEAN + sigma * rng.standard_normal((n_paths, 3))
    out = [u]
    for _ in range(steps):
        u = ocean.current_next(u, rng.standard_normal(u.shape), dt, p)
        out.append(u)
    return np.stack(out)


def test_stationary_variance_is_sigma_squared() -> None:
    """Started stationary, the exact step keeps mean u_c and variance sigma^2 at every step."""
    n, steps, dt = 20000, 40, 0.25  # dt/tau = 1/8: 40 steps span 5 tau
    paths = _stationary_paths(FREE, n, steps, dt, seed=11)
    m = n * 3  # samples per step (the axes are independent)
    sigma2 = float(FREE.current_sigma) ** 2
    dev = paths - MEAN
    var = np.mean(dev**2, axis=(1, 2))
    # SE of a variance estimate: sigma^2 sqrt(2/m) = 0.58 % for m = 60000; 5 SE = 2.9 %.
    assert_allclose(var, sigma2, rtol=5.0 * math.sqrt(2.0 / m))
    # SE of the mean: sigma / sqrt(n) per axis.
    assert_allclose(np.mean(paths, axis=1), np.broadcast_to(MEAN, (steps + 1, 3)), rtol=0,
                    atol=5.0 * float(FREE.current_sigma) / math.sqrt(n))


def test_transient_variance_from_the_mean() -> None:
    """CurrentProcess starts at the mean: Var(u_k) = sigma^2 (1 - e^{-2 k dt/tau})."""
    n, dt = 20000, 0.25
    proc = ocean.CurrentProcess(FREE, shape=(n,))
    assert_array_equal(proc.value(), np.broadcast_to(MEAN, (n, 3)))
    sigma2, tau, m = float(FREE.current_sigma) ** 2, float(FREE.current_time_constant), 3 * n
    for k in range(1, 25):
        u = proc.advance(dt)
        expected = sigma2 * -math.expm1(-2.0 * k * dt / tau)
        assert_allclose(np.mean((u - MEAN) ** 2), expected, rtol=5.0 * math.sqrt(2.0 / m))


@pytest.mark.parametrize("lag", [1, 4, 16])
def test_autocorrelation_decays_as_exp_minus_lag_over_tau(lag: int) -> None:
    """Corr(u_k, u_{k+n}) = e^{-n dt/tau}, the exact discretization at any dt."""
    n, dt = 20000, 0.25
    paths = _stationary_paths(FREE, n, lag, dt, seed=12) - MEAN
    a, b = paths[0].ravel(), paths[lag].ravel()
    rho = float(np.mean(a * b) / math.sqrt(np.mean(a * a) * np.mean(b * b)))
    expected = math.exp(-lag * dt / float(FREE.current_time_constant))
    # SE of a correlation estimate: (1 - rho^2) / sqrt(m); m = 60000.
    assert abs(rho - expected) <= 5.0 * (1.0 - expected**2) / math.sqrt(a.size)


def test_same_seed_same_sequence_other_seed_other() -> None:
    def sequence(seed: int) -> np.ndarray:
        proc = ocean.CurrentProcess(dataclasses.replace(FREE, current_seed=seed))
        return np.stack([proc.value()] + [proc.advance(0.01) for _ in range(50)])

    first, again, other = sequence(5), sequence(5), sequence(6)
    assert_array_equal(first, again)
    assert_array_equal(first[0], MEAN)  # state 0 is the mean
    assert np.all(np.any(first[1:] != other[1:], axis=-1))
    # The value after k advances is current_next over the seed's normal draws, in order:
    # the same call on the same float64 inputs and shapes as advance makes, so the same
    # bits on any machine (as below, where the process is checked against current_next).
    rng = np.random.default_rng(5)
    u = MEAN
    for k in range(1, 51):
        u = ocean.current_next(u, rng.standard_normal(3), 0.01, FREE)
        assert_array_equal(first[k], u)


@pytest.mark.parametrize("changes", [
    {},  # the paper case
    {"current_time_constant": 10.0},  # sigma = 0
    {"current_sigma": 0.1, "current_max_speed": 1.0},  # tau = 0
    {"current_seed": 9, "current_max_speed": 2.0},
])
def test_steady_current_is_the_mean_bit_for_bit(changes: dict[str, float]) -> None:
    """tau = 0 or sigma = 0: the current is exactly u_c, and the closed loop the paper's."""
    p = dataclasses.replace(ocean.OceanParams(), **changes)
    assert not ocean.gauss_markov_on(p)
    proc = ocean.CurrentProcess(p)
    for _ in range(20):
        assert_array_equal(proc.advance(0.001), MEAN)
    assert_array_equal(ocean.current_next(np.array([3.0, 2.0, 1.0]), np.ones(3), 0.01, p), MEAN)
    # Bits held equal on any machine: the steady current reads none of the fields p
    # changes, so V_f and the closed loop below make the paper case's operations in its
    # order on the same inputs; a steady current computed any other way would show here.
    assert ocean.fluid_speed_bound(p, -5.0) == ocean.fluid_speed_bound(ocean.OceanParams(), -5.0)

    paper = Scenario()
    paper = dataclasses.replace(paper, run=dataclasses.replace(paper.run, steps=200))
    ref = simulate(paper)
    assert_array_equal(ref["current"], np.broadcast_to(MEAN, ref["current"].shape))
    run = simulate(dataclasses.replace(paper, ocean=p))
    for key in ref:
        assert_array_equal(run[key], ref[key], err_msg=key)


def test_clip_holds_and_bounds_the_fluid_speed() -> None:
    """A wild process (sigma 1 m/s) clipped at 0.8 m/s never goes faster; V_f uses the clip."""
    p = ocean.OceanParams(current_time_constant=1.0, current_sigma=1.0, current_max_speed=0.8)
    proc = ocean.CurrentProcess(p, shape=(1000,))
    speeds = np.stack([np.linalg.norm(proc.advance(0.1), axis=-1) for _ in range(100)])
    assert np.max(speeds) <= 0.8 * (1.0 + 1e-15)
    assert np.mean(speeds > 0.8 * (1.0 - 1e-12)) > 0.1  # the clip is active, often
    assert ocean.fluid_speed_bound(p, -5.0) == pytest.approx(
        0.8 + ocean.wave_speed_amplitude(p, -5.0), rel=1e-15)
    # The clip scales the vector: its direction is kept.
    u = ocean.current_next(MEAN, np.array([10.0, 10.0, 0.0]), 1.0, p)
    assert_allclose(np.linalg.norm(u), 0.8, rtol=1e-15)
    assert_allclose(u[0], u[1], rtol=0.2)  # mostly along the (1, 1, 0) kick


def test_batched_parameters_step_each_arm_its_own_way() -> None:
    """A batch of two arms, one steady: that one is the mean exactly, the other varies."""
    p = ocean.OceanParams(current_time_constant=np.array([0.0, 5.0]), current_sigma=0.1,
                          current_max_speed=1.0)
    assert_array_equal(ocean.gauss_markov_on(p), [False, True])
    proc = ocean.CurrentProcess(p)
    values = np.stack([proc.advance(0.01) for _ in range(30)])
    assert values.shape == (30, 2, 3)
    assert_array_equal(values[:, 0], np.broadcast_to(MEAN, (30, 3)))
    assert np.all(values[:, 1] != MEAN)
    # |u_c| = sqrt(0.25) and the clip 1.0 are exact; the waves' term is the same call
    assert_array_equal(ocean.fluid_speed_bound(p, -5.0),
                       np.array([0.5, 1.0]) + ocean.wave_speed_amplitude(p, -5.0))
    # A batch from the initial state alone (shape (3,)) draws an independent path per arm.
    batch = ocean.CurrentProcess(FREE, shape=(3,))
    batch.advance(0.1)
    assert len({tuple(row) for row in batch.value()}) == 3
    # uniform_current puts the arm's current at every one of its points.
    points = np.zeros((2, 4, 3))
    assert_array_equal(ocean.uniform_current(points, values[-1]),
                       np.broadcast_to(values[-1][:, None, :], (2, 4, 3)))


def test_set_params_keeps_the_state_and_applies_from_the_next_step() -> None:
    proc = ocean.CurrentProcess(FREE)
    for _ in range(10):
        proc.advance(0.05)
    state = proc.value().copy()
    wider = dataclasses.replace(FREE, current_sigma=0.3, current=(0.2, 0.1, 0.0))
    proc.set_params(wider)
    assert_array_equal(proc.value(), state)  # nothing jumps
    twin = np.random.default_rng(FREE.current_seed)
    twin.standard_normal((10, 3))  # the draws already made
    assert_array_equal(proc.advance(0.05),
                       ocean.current_next(state, twin.standard_normal(3), 0.05, wider))
    # A new seed restarts the noise from that seed; the state still keeps its value.
    state = proc.value().copy()
    reseeded = dataclasses.replace(wider, current_seed=42)
    proc.set_params(reseeded)
    assert_array_equal(proc.advance(0.05), ocean.current_next(
        state, np.random.default_rng(42).standard_normal(3), 0.05, reseeded))
    # Turned steady, the current is the (new) mean from the next step on.
    steady = dataclasses.replace(reseeded, current_sigma=0.0, current=(0.0, 0.3, 0.0))
    proc.set_params(steady)
    assert_array_equal(proc.advance(0.05), [0.0, 0.3, 0.0])
    # Before the first step, new parameters give a new state 0: their mean.
    fresh = ocean.CurrentProcess(FREE)
    fresh.set_params(steady)
    assert_array_equal(fresh.value(), [0.0, 0.3, 0.0])
    # dt = 0 is no step and draws nothing; dt < 0 is refused.
    assert_array_equal(proc.advance(0.0), [0.0, 0.3, 0.0])
    with pytest.raises(ValueError, match="dt"):
        proc.advance(-0.001)


@pytest.mark.parametrize(("kwargs", "field"), [
    ({"current_time_constant": -1.0}, "current_time_constant"),
    ({"current_time_constant": math.nan}, "current_time_constant"),
    ({"current_sigma": -0.1, "current_max_speed": 1.0}, "current_sigma"),
    ({"current_sigma": math.inf, "current_max_speed": 1.0}, "current_sigma"),
    ({"current_max_speed": -1.0}, "current_max_speed"),
    ({"current_max_speed": math.inf}, "current_max_speed"),
    ({"current_sigma": 0.1}, "current_max_speed"),  # no clip: no true bound
    ({"current_sigma": 0.1, "current_max_speed": 0.3}, "current_max_speed"),  # below |u_c|
    ({"current_max_speed": 0.4}, "current_max_speed"),  # below |u_c| = 0.5
    ({"current_seed": -1}, "current_seed"),
    ({"current_seed": 1.5}, "current_seed"),
    ({"current_seed": True}, "current_seed"),
])
def test_bad_current_parameters_are_refused_naming_the_field(kwargs: dict[str, object],
                                                             field: str) -> None:
    with pytest.raises(ValueError, match=field):
        ocean.OceanParams(**kwargs)  # type: ignore[arg-type]


def test_scenario_is_the_paper_case_with_the_gauss_markov_current() -> None:
    sc, paper = load_scenario(GM_PARAMS), load_scenario(CONFIG / "paper_case.yaml")
    assert (sc.ocean.current_time_constant, sc.ocean.current_sigma,
            sc.ocean.current_max_speed, sc.ocean.current_seed) == (10.0, 0.1, 1.0, 7)
    assert ocean.gauss_markov_on(sc.ocean)
    assert dataclasses.replace(sc.ocean, current_time_constant=0.0, current_sigma=0.0,
                               current_max_speed=0.0, current_seed=0) == paper.ocean
    assert sc.arm == paper.arm and sc.run == paper.run
    assert float(sc.controller.fluid_speed_bound) == pytest.approx(1.10743, abs=1e-5)


# -- the ocean node ----------------------------------------------------------------------


def _feed(node, k: int, dt_ns: int = 1_000_000) -> np.ndarray:
    """Hand the node step k's /clock and hydro points (serialized, as its raw
    subscriptions take them); the current it published."""
    from rclpy.serialization import serialize_message

    from uw_arm_sim.graph import cdr

    sent: list = []
    node.pub_current = SimpleNamespace(publish=sent.append)
    node.answering = True  # as once its answers' readers matched (the node is not spun)
    clock = Clock()
    clock.clock = convert.stamp_from_ns(k * dt_ns, type(clock.clock))
    node.on_clock(serialize_message(clock))
    node.on_points(serialize_message(convert.multiarray_from_points(
        np.zeros((2, 3)) + [0.1, 0.0, -4.8], Float64MultiArray)))
    (data,) = sent
    return convert.points_from_multiarray(cdr.parse_multiarray(data))


def test_ocean_node_live_change_keeps_the_current(context) -> None:
    """In-process: a live change of sigma keeps the state and acts from the next step."""
    from uw_ocean_env.node import OceanNode

    gm = {"current_time_constant": 10.0, "current_sigma": 0.1, "current_max_speed": 1.0,
          "current_seed": 7}
    node = OceanNode(context=context, parameter_overrides=[
        Parameter(name, value=value) for name, value in gm.items()])
    try:
        p = dataclasses.replace(ocean.OceanParams(), **gm)
        ref = ocean.CurrentProcess(p)
        assert_array_equal(_feed(node, 0), np.broadcast_to(ref.value(), (2, 3)))
        for k in range(1, 6):
            assert_array_equal(_feed(node, k), np.broadcast_to(ref.advance(0.001), (2, 3)))
        refused = node.set_parameters_atomically([Parameter("current_sigma", value=0.2),
                                                  Parameter("current_max_speed", value=0.0)])
        assert not refused.successful and "current_max_speed" in refused.reason
        assert node.params == p  # nothing changed
        (accepted,) = node.set_parameters([Parameter("current_sigma", value=0.2)])
        assert accepted.successful
        ref.set_params(dataclasses.replace(p, current_sigma=0.2))
        for k in range(6, 10):
            assert_array_equal(_feed(node, k), np.broadcast_to(ref.advance(0.001), (2, 3)))
    finally:
        node.destroy_node()


# -- the process graph -------------------------------------------------------------------

STEPS = 200


@pytest.mark.process
def test_process_graph_with_gauss_markov_current_equals_the_reference(tmp_path, launch):
    """The four executables on config/gauss_markov_current.yaml equal closed_loop to 1e-12."""
    bag = tmp_path / "gm"
    recorder = launch("recorder", "-p", f"recorder:bag_path:={bag}", params=None)
    # min_subscriptions 2: the peers answer once the recorder reads their answers too.
    peers = [launch(node, "-p", "min_subscriptions:=2", params=GM_PARAMS)
             for node in ("ocean", "controller")]
    plant = launch("plant", "-p", f"plant:steps:={STEPS}", "-p", "plant:min_subscriptions:=2",
                   params=GM_PARAMS)
    assert plant.wait(timeout=120) == 0
    assert interrupt(*peers, recorder) == [0, 0, 0]

    sc = load_scenario(GM_PARAMS)
    ref = simulate(dataclasses.replace(sc, run=dataclasses.replace(sc.run, steps=STEPS)))
    counts = {t["name"]: t["count"] for t in bagio.bag_info(bag)["topics"]}
    assert counts[topics.OCEAN_CURRENT] == STEPS + 1
    run = bagio.bag_arrays(bag)
    # The current varies (not the mean), uniformly over the arm's points.
    assert np.all(ref["current"][1:] != MEAN)
    assert_array_equal(ref["current"][:, 0], ref["current"][:, 1])
    assert_array_equal(run["t"], ref["t"])  # ns / 1e9 of the same integers: exact
    for key, ref_key in (("current", "current"), ("wave", "wave"), ("q", "q"), ("dq", "dq"),
                         ("commands", "tau"), ("estimates", "a_hat"),
                         ("hydro_points", "points")):
        assert_allclose(run[key], ref[ref_key], rtol=0, atol=1e-12, err_msg=key)
