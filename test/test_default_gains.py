"""Default gains for any arm (uw_arm_controller.nlink.default_gains; docs/tuning.md).

The rule by its invariants (the sampled loop's fastest rate within the budget, given gains
kept, gains scaled with 1/dt), then the acceptance test of issue 12.1: 40 seeded random
arms, each 3 s of the default trajectory under adaptive_robust, adaptive and baseline
with no gains given, stepped together in one batch per arm (arm_loop); none diverges.
"""
from __future__ import annotations

import dataclasses
import time

import numpy as np
import pytest
from numpy.testing import assert_allclose

from uw_arm_controller import nlink
from uw_arm_sim.experiment import arm_loop
from uw_arm_sim.experiment.arm_scenario import ArmScenario, load_arm_scenario
from uw_arm_sim.model import arm, dynamics, linear_params
from uw_arm_sim.model.arm_files import arm_model, load_description
from uw_arm_sim.model.config import CONFIG_DIRS, RunParams
from uw_arm_sim.model.sea import OceanParams
from uw_arm_sim.plant.supervision import SupervisionParams

ARMS = 40
#: A run diverged if its state is not finite or a joint passes the plant's speed limit.
MAX_SPEED = SupervisionParams().max_joint_speed
#: Measured: 38 of 40 (median RMS ratio to the baseline 0.974, worst 1.004; 18 min on a
#: loaded 2-core box, about 7 unloaded). "Most" is asserted.
MIN_WINS = 30
AXES = {"horizontal": ((0.0, 0.0, 1.0),), "vertical": ((0.0, -1.0, 0.0),),
        "mixed": ((0.0, 0.0, 1.0), (0.0, -1.0, 0.0), (1.0, 0.0, 0.0))}


def random_arm(seed: int) -> arm.ArmDescription:
    """Issue 12.1's arm: 2 to 6 revolute links, all horizontal-plane (vertical axes), all
    vertical-plane, or mixed axes; masses 0.3 to 20 kg, lengths 0.1 to 1 m, added mass up
    to the dry mass; drag, buoyancy and friction on; lumped or strip theory."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 7))
    kind = tuple(AXES)[seed % 3]
    links: list[arm.Link] = []
    for i in range(n):
        length, mass, radius = rng.uniform(0.1, 1.0), rng.uniform(0.3, 20.0), \
            rng.uniform(0.02, 0.08)
        axes = AXES[kind]
        axis = axes[int(rng.integers(0, len(axes)))] if i else axes[0]
        i_axial, i_cross = 0.5 * mass * radius**2, mass * (3 * radius**2 + length**2) / 12
        m_a = rng.uniform(0.0, 1.0) * mass
        links.append(arm.Link(
            name=f"l{i + 1}", length=length, radius=radius, mass=mass,
            centroid=(length / 2, 0.0, 0.0), inertia=(i_axial, i_cross, i_cross),
            origin=(links[-1].length if links else 0.0, 0.0, 0.0), axis=axis,
            added_mass=(0.0, m_a, m_a), volume=rng.uniform(0.2, 1.0) * mass / 2000.0,
            drag=rng.uniform(0.5, 30.0) * length,
            coulomb=rng.uniform(0.0, 0.1) * mass * length,
            viscous=rng.uniform(0.01, 0.2) * mass * length))
    return arm.ArmDescription(name=f"random{seed}_{kind}", links=tuple(links),
                              base=(0.0, 0.0, -3.0),
                              hydro_model="strip" if seed % 2 else "lumped")


def fastest_rate(desc: arm.ArmDescription, p: nlink.NLinkControllerParams) -> float:
    """max over the trajectory samples of eig(H*^-1 (K_D + rho_max/eps I)) + max K, 1/s."""
    model = arm_model(desc)
    n = desc.dof
    t = np.linspace(0.0, 2.0, 64)
    qd, dqd, _ = nlink.desired_trajectory(t, p)
    b = np.array([link.drag for link in desc.links])
    rho = np.max(nlink.robust_bound(qd, dqd, nlink.DRAG_OVERSHOOT * np.broadcast_to(
        b, (len(t), n)), model, p.fluid_speed_bound))
    h = dynamics.inertia(qd, model)
    gain = np.diag(p.K_D) + rho / p.eps * np.eye(n)
    return float(np.max(np.linalg.eigvals(np.linalg.solve(h, np.broadcast_to(
        gain, h.shape))).real)) + max(p.K)


@pytest.mark.parametrize("seed", range(0, ARMS, 7))
@pytest.mark.parametrize("dt", [0.001, 0.004])
def test_derived_gains_keep_the_sampled_loop_in_budget(seed, dt):
    desc = random_arm(seed)
    p = nlink.nlink_controller({}, desc, OceanParams(), dt)
    # 64 samples here against the rule's 16: the budget holds between them, with margin.
    assert fastest_rate(desc, p) * dt <= nlink.RATE_BUDGET * 1.25
    assert all(v > 0 for v in (*p.K, *p.K_D, p.eps, p.gamma_inertial, p.gamma_drag,
                               p.gamma_friction))


def test_derived_gains_scale_with_the_step_and_keep_what_is_given():
    desc = load_description("four_link")
    fine = nlink.nlink_controller({}, desc, OceanParams(), 0.0005)
    coarse = nlink.nlink_controller({}, desc, OceanParams(), 0.01)
    assert max(coarse.K_D) < max(fine.K_D)
    given = nlink.nlink_controller({"K_D": [1.0, 2.0, 3.0, 4.0], "eps": 0.3}, desc,
                                   OceanParams())
    assert given.K_D == (1.0, 2.0, 3.0, 4.0) and given.eps == 0.3
    with pytest.raises(ValueError, match="no stable gains"):
        nlink.nlink_controller({"K": [600.0] * 4}, desc, OceanParams(), 0.001)


def test_shipped_scenarios_give_their_gains():
    """Their tables stay: every shipped arm scenario with gains states all of them."""
    for path in sorted(CONFIG_DIRS[0].glob("*.yaml")):
        text = path.read_text()
        if "arm_description" not in text or path.stem in ("four_link", "alpha5"):
            continue
        for name in nlink.GAIN_FIELDS:
            assert f"    {name}:" in text, (path.name, name)


def run_modes(desc: arm.ArmDescription, steps: int = 3000,
              ctrl: nlink.NLinkControllerParams | None = None) -> tuple[np.ndarray, list]:
    """RMS end-effector error (mm) of each mode, and the step each diverged (None)."""
    n = desc.dof
    ctrl = ctrl or nlink.nlink_controller({}, desc, OceanParams())
    ctrl = dataclasses.replace(ctrl, mode=np.array(nlink.MODES))
    sc = ArmScenario(desc, OceanParams(), RunParams(steps=steps, initial_q=(0.0,) * n,
                                                    initial_dq=(0.0,) * n), ctrl)
    err2, diverged = np.zeros(len(nlink.MODES)), [None] * len(nlink.MODES)
    qd, _, _ = nlink.desired_trajectory(np.arange(steps + 1) * sc.run.dt_ns / 1e9, ctrl)
    ee_d = dynamics.end_effector(qd, sc.model)  # all steps at once
    with np.errstate(all="ignore"):  # a diverging copy is recorded, not warned about
        for s in arm_loop.steps(sc, np.zeros((len(nlink.MODES), 2 * n))):
            e = dynamics.end_effector(s.x[:, :n], sc.model) - ee_d[s.k]
            err2 += np.sum(e * e, axis=-1)
            ok = np.all(np.isfinite(s.x), axis=-1) & (np.max(np.abs(s.x[:, n:]), axis=-1)
                                                      <= MAX_SPEED)
            for m in np.flatnonzero(~ok):
                diverged[m] = s.k if diverged[m] is None else diverged[m]
            if all(d is not None for d in diverged):
                break
    return 1e3 * np.sqrt(err2 / (steps + 1)), diverged


def test_the_issues_four_link_arm_is_stable_on_default_gains_and_was_not_on_the_old():
    desc = load_description("four_link")
    rms, diverged = run_modes(desc)
    assert diverged == [None] * 3, diverged
    assert rms[0] < rms[2]
    old = nlink.nlink_controller({"K": [10.0] * 4, "K_D": [50.0] * 4, "gamma_inertial": 0.5,
                                  "gamma_drag": 50.0, "gamma_friction": 1.0, "eps": 0.01},
                                 desc, OceanParams())
    _, diverged_old = run_modes(desc, 600, old)
    assert all(d is not None for d in diverged_old), diverged_old


def test_the_shipped_four_link_scenario_is_the_default_gains():
    sc = load_arm_scenario(CONFIG_DIRS[0] / "four_link.yaml")
    # Exact: the file states no gain, so both sides are default_gains of the same arm, step
    # and V_f (the file's, passed on), the same calls on the same inputs in this process.
    assert sc.controller == nlink.nlink_controller(
        {"fluid_speed_bound": sc.controller.fluid_speed_bound}, sc.description, sc.ocean)
    st = linear_params.structure(sc.model)
    assert_allclose(nlink.gains(st, sc.controller)[:st.n_base], sc.controller.gamma_inertial)


@pytest.mark.slow
def test_forty_random_arms_run_3_s_on_default_gains_and_none_diverges():
    """Issue 12.1's acceptance: no arm diverges in any mode; adaptive_robust beats the
    baseline on most (the table and the count are printed: pytest -s)."""
    start = time.monotonic()
    rows, wins = [], 0
    for seed in range(ARMS):
        desc = random_arm(seed)
        rms, diverged = run_modes(desc)
        wins += int(rms[0] < rms[2])
        rows.append((seed, desc, rms, diverged))
    print(f"\n{'arm':<20} {'n':>1} {'hydro':<6} " + " ".join(f"{m:>15}" for m in nlink.MODES)
          + "  (RMS end-effector error, mm)")
    for _seed, desc, rms, diverged in rows:
        cells = [f"{r:15.2f}" if d is None else f"{'diverged@' + str(d):>15}"
                 for r, d in zip(rms, diverged, strict=True)]
        print(f"{desc.name:<20} {desc.dof:>1} {desc.hydro_model:<6} " + " ".join(cells))
    ratio = np.array([r[2][0] / r[2][2] for r in rows])
    print(f"adaptive_robust beats baseline on {wins} of {ARMS} arms; its RMS over the "
          f"baseline's: median {np.median(ratio):.3f}, min {ratio.min():.3f}, max "
          f"{ratio.max():.3f}; {time.monotonic() - start:.0f} s")
    bad = [(r[1].name, r[3]) for r in rows if any(d is not None for d in r[3])]
    assert not bad, f"diverged (step per mode {nlink.MODES}): {bad}"
    assert wins >= MIN_WINS
