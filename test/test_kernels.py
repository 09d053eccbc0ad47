"""The compiled n-link core (uw_arm_sim.model.kernels) equals its numpy reference.

dynamics.step vs dynamics.reference_step, linear_params.full_regressor vs
reference_full_regressor, nlink.robust_bound, nlink.control and nlink.refine vs their
reference_ versions: to 1e-12 of the size of what is compared, for the shipped arms and random 3-D
arms (lumped and strip, friction, a cos-scaled added mass, 1 to 6 links), one arm and
batches (with per-arm gains), and every mode of the law.
"""
from __future__ import annotations

import dataclasses

import numba
import numpy as np
import pytest
from numpy.testing import assert_allclose

from uw_arm_controller import nlink
from uw_arm_sim.experiment.arm_scenario import load_arm_scenario
from uw_arm_sim.experiment.scenario import scenario_path
from uw_arm_sim.model import arm, dynamics, kernels, linear_params

TOL = 1e-12  #: relative to the largest entry compared
#: why the paper plant's one-arm step cannot run as plain Python
NO_PYTHON_FMA = ("paper_kernels' one-arm solve calls LLVM's fma through a numba intrinsic, "
                 "which has no pure-Python body")


def needs_jit(why: str) -> pytest.MarkDecorator:
    """Skip under NUMBA_DISABLE_JIT=1 (the kernels run as plain Python), saying why."""
    return pytest.mark.skipif(numba.config.DISABLE_JIT, reason=f"NUMBA_DISABLE_JIT=1: {why}")


def random_arm(seed: int, n: int, strip: bool) -> arm.ArmDescription:
    """A random 3-D arm with every hydrodynamic term on; the last link's added mass and
    drag scale with cos q_j of a random joint j."""
    rng = np.random.default_rng(seed)
    links = []
    for i in range(n):
        axis = rng.normal(size=3)
        length = float(rng.uniform(0.2, 0.6))
        links.append(arm.Link(
            name=f"l{i + 1}", length=length, radius=0.04, mass=float(rng.uniform(1.0, 4.0)),
            centroid=(length / 2, *rng.uniform(-0.05, 0.05, 2)),
            inertia=(0.02, 0.03, 0.04, 0.001, 0.002, -0.001),
            origin=tuple(rng.uniform(-0.2, 0.4, 3)) if i else (0.0, 0.0, 0.0),
            rpy=tuple(rng.uniform(-1.0, 1.0, 3)), axis=tuple(axis / np.linalg.norm(axis)),
            added_mass=(0.1, 0.3, 0.4), added_inertia=(0.0, 0.001, 0.002), volume=0.002,
            buoyancy_centre=tuple(rng.uniform(-0.1, 0.3, 3)),
            drag=float(rng.uniform(0.5, 5.0)), coulomb=0.3 * (i % 2), viscous=0.2,
            scale_joint=int(rng.integers(1, n + 1)) if i == n - 1 else 0))
    return arm.ArmDescription(links=tuple(links), base=(0.1, -0.2, -3.0),
                              base_rpy=tuple(rng.uniform(-1.0, 1.0, 3)),
                              hydro_model="strip" if strip else "lumped", strip_points=3)


SHIPPED = ("paper_arm", "vertical_two_link", "three_link")
RANDOM = ((1, False), (2, True), (3, False), (4, True), (6, False))


def cases() -> list[tuple[str, arm.ArmModel]]:
    out = [(name, load_arm_scenario(scenario_path(name)).model) for name in SHIPPED]
    out += [(f"random{n}{'s' if strip else ''}",
             arm.model_from_description(random_arm(10 + n, n, strip))) for n, strip in RANDOM]
    return out


CASES = cases()
IDS = [name for name, _ in CASES]


def close(actual: np.ndarray, desired: np.ndarray, what: str) -> None:
    scale = max(float(np.max(np.abs(desired))), 1.0)
    assert_allclose(actual, desired, rtol=0, atol=TOL * scale, err_msg=what)


def states(model: arm.ArmModel, batch: tuple[int, ...], seed: int = 0) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    n = model.dof
    return {"q": rng.uniform(-np.pi, np.pi, batch + (n,)),
            "dq": rng.uniform(-2.0, 2.0, batch + (n,)),
            "du": rng.uniform(-2.0, 2.0, batch + (n,)),
            "ddu": rng.uniform(-5.0, 5.0, batch + (n,)),
            "tau": rng.uniform(-3.0, 3.0, batch + (n,)),
            "u": rng.uniform(-0.5, 0.5, batch + (model.n_points, 3))}


@pytest.mark.parametrize("name,model", CASES, ids=IDS)
@pytest.mark.parametrize("batch", [(), (5,), (2, 3)], ids=["one", "B5", "B2x3"])
def test_rk4_step_equals_the_numpy_reference(name, model, batch):
    s = states(model, batch)
    x = np.concatenate((s["q"], s["dq"]), axis=-1)
    for dt in (1e-3, 0.05):
        close(dynamics.step(x, s["tau"], s["u"], dt, model),
              dynamics.reference_step(x, s["tau"], s["u"], dt, model), f"{name} dt={dt}")


@pytest.mark.parametrize("name,model", CASES[:4], ids=IDS[:4])
def test_rk4_step_broadcasts_like_the_reference(name, model):
    """A held torque and still water shared by a batch of states, as the sweeps pass them."""
    s = states(model, (4,))
    x = np.concatenate((s["q"], s["dq"]), axis=-1)
    tau, u = s["tau"][0], np.zeros((model.n_points, 3))
    close(dynamics.step(x, tau, u, 1e-3, model), dynamics.reference_step(x, tau, u, 1e-3, model),
          name)


@pytest.mark.parametrize("name,model", CASES, ids=IDS)
def test_regressor_equals_the_numpy_reference(name, model):
    for batch in ((), (6,)):
        s = states(model, batch, seed=1)
        close(linear_params.full_regressor(s["q"], s["dq"], s["du"], s["ddu"], model),
              linear_params.reference_full_regressor(s["q"], s["dq"], s["du"], s["ddu"], model),
              name)


@pytest.mark.parametrize("name,model", CASES, ids=IDS)
def test_robust_bound_equals_the_numpy_reference(name, model):
    for batch in ((), (6,)):
        s = states(model, batch, seed=2)
        b_hat = np.random.default_rng(3).uniform(-0.5, 3.0, batch + (model.dof,))
        v_f = np.linspace(0.0, 1.5, 6)[: batch[0]] if batch else 0.7
        close(nlink.robust_bound(s["q"], s["dq"], b_hat, model, v_f),
              nlink.reference_robust_bound(s["q"], s["dq"], b_hat, model, v_f), name)


def law_params(model: arm.ArmModel, mode: str) -> nlink.NLinkControllerParams:
    """Constant and pose-dependent damping (K_D(q) = diag(K_D) + lambda H0(q)), a gain per
    parameter."""
    n = model.dof
    n_params = len(linear_params.structure(model).names)
    return nlink.NLinkControllerParams(
        K=tuple(np.linspace(5.0, 10.0, n)), K_D=tuple(np.linspace(20.0, 40.0, n)),
        damping_rate=60.0, gamma_scale=tuple(np.linspace(0.5, 2.0, n_params)),
        amplitude=tuple(np.linspace(0.3, 0.7, n)), q0=tuple(np.linspace(-0.2, 0.2, n)),
        fluid_speed_bound=0.8, mode=mode)


@pytest.mark.parametrize("name,model", CASES, ids=IDS)
@pytest.mark.parametrize("mode", nlink.MODES)
def test_law_equals_the_numpy_reference(name, model, mode):
    st = linear_params.structure(model)
    p = law_params(model, mode)
    n_params = len(st.names)
    rng = np.random.default_rng(5)
    # one arm
    s = states(model, (), seed=4)
    theta = rng.uniform(-1.0, 1.0, n_params)
    for got, want in zip(nlink.control(0.37, s["q"], s["dq"], theta, model, st, p),
                         nlink.reference_control(0.37, s["q"], s["dq"], theta, model, st, p),
                         strict=True):
        close(got, want, f"{name} {mode} one arm")
    # a batch with per-arm gains, times and trajectories (as a sweep stacks them)
    b = 5
    s = states(model, (b,), seed=6)
    pb = dataclasses.replace(p, K=np.asarray(p.K) * rng.uniform(0.5, 1.5, (b, 1)),
                             gamma_drag=rng.uniform(1.0, 50.0, b),
                             damping_rate=np.array([0.0, 10.0, 60.0, 150.0, 0.0]),
                             fluid_speed_bound=rng.uniform(0.0, 1.0, b),
                             eps=rng.uniform(0.01, 0.2, b))
    theta = rng.uniform(-1.0, 1.0, (b, n_params))
    t = np.linspace(0.0, 2.0, b)
    for got, want in zip(nlink.control(t, s["q"], s["dq"], theta, model, st, pb),
                         nlink.reference_control(t, s["q"], s["dq"], theta, model, st, pb),
                         strict=True):
        close(got, want, f"{name} {mode} batch")


@pytest.mark.parametrize("name,model", CASES, ids=IDS)
def test_refine_equals_the_numpy_reference(name, model):
    """The composite update, the box and the inertia projection, with the band tight
    enough that the random estimates leave it."""
    st = linear_params.structure(model)
    n_params = len(st.names)
    rng = np.random.default_rng(7)
    b = 4
    s = states(model, (b,), seed=8)
    nominal = linear_params.parameters(s["q"][0], model, st, dry=True)
    p = dataclasses.replace(law_params(model, "adaptive"), prediction_gain=0.05,
                            inertia_ratio_min=0.8, inertia_ratio_max=1.5,
                            theta_min=tuple(nominal - 3.0), theta_max=tuple(nominal + 3.0))
    theta = nominal + rng.uniform(-1.0, 1.0, (b, n_params))
    theta_next = theta + rng.uniform(-0.1, 0.1, (b, n_params))
    for previous in (None, (s["du"], s["tau"])):
        got = nlink.refine(theta, theta_next, s["q"], s["dq"], previous, 1e-3, model, st, p)
        for i in range(b):
            want = nlink.reference_refine(
                theta[i], theta_next[i], s["q"][i], s["dq"][i],
                None if previous is None else (previous[0][i], previous[1][i]), 1e-3, model,
                st, p)
            close(got[i], want, f"{name} refine {i}")
        if previous is not None:  # the prediction part moved them
            assert not np.allclose(got, np.clip(theta_next, nominal - 3.0, nominal + 3.0))


def test_a_model_is_packed_once_and_a_new_model_anew():
    model = CASES[0][1]
    assert kernels.packed(model) is kernels.packed(model)
    other = arm.model_from_description(model.description)
    assert kernels.packed(other) is not kernels.packed(model)


@needs_jit("it counts the compiled versions of numba's dispatchers; " + NO_PYTHON_FMA)
def test_one_compiled_version_serves_every_call():
    """Read-only, broadcast and strided inputs (a message's buffer, a held torque) are
    passed as the kernels' one type: no call compiles a second version."""
    kernels.warm_up()
    model = CASES[2][1]
    st = linear_params.structure(model)
    p = law_params(model, "adaptive_robust")
    s = states(model, (3,))
    x = np.concatenate((s["q"], s["dq"]), axis=-1)
    frozen = x[0].copy()
    frozen.flags.writeable = False
    dynamics.step(frozen, s["tau"][0], np.zeros((model.n_points, 3)), 1e-3, model)
    dynamics.step(x[:, ::1], s["tau"][0], s["u"], 1e-3, model)
    theta = np.zeros(len(st.names))
    nlink.step(theta, 0.5, frozen[: model.dof], frozen[model.dof:], 1e-3, model, st, p)
    nlink.control(np.zeros(3), x[:, : model.dof], x[:, model.dof:], theta, model, st, p)
    linear_params.regressor(s["q"].T.T, s["dq"], s["du"], s["ddu"], model, st)
    dynamics.hydro_points(frozen[: model.dof], model)
    for kernel in (kernels.rk4, kernels.full_regressor, kernels.robust_bound, kernels.control,
                   kernels.hydro_points):
        assert len(kernel.signatures) == 1, (kernel, kernel.signatures)


@pytest.mark.parametrize("name,model", CASES, ids=IDS)
def test_hydro_points_equal_the_numpy_reference(name, model):
    for batch in ((), (4,), (2, 3)):
        q = states(model, batch, seed=7)["q"]
        close(dynamics.hydro_points(q, model), dynamics.reference_hydro_points(q, model), name)


@pytest.mark.parametrize("name,model", [CASES[i] for i in (2, 4, 6)],
                         ids=[IDS[i] for i in (2, 4, 6)])
def test_a_batch_of_true_arms_steps_each_as_alone(name, model):
    """dynamics.step with TrueArms (one added mass and drag per state, as a sweep over
    them runs) equals each state stepped with its own arm."""
    desc = model.description
    scales = ((1.0, 1.0), (0.5, 2.0), (1.7, 0.3), (0.0, 0.0))
    models = [arm.model_from_description(dataclasses.replace(desc, links=tuple(
        dataclasses.replace(link, added_mass=tuple(a * v for v in link.added_mass),
                            added_inertia=tuple(a * v for v in link.added_inertia),
                            drag=d * link.drag) for link in desc.links))) for a, d in scales]
    arms = dynamics.true_arms(models)
    s = states(model, (len(models),), seed=8)
    x = np.concatenate((s["q"], s["dq"]), axis=-1)
    got = dynamics.step(x, s["tau"], s["u"], 1e-3, models[0], arms)
    for i, m in enumerate(models):
        close(got[i], dynamics.reference_step(x[i], s["tau"][i], s["u"][i], 1e-3, m), name)
    assert not np.allclose(got[1], dynamics.step(x[1], s["tau"][1], s["u"][1], 1e-3, model))
    other = arm.model_from_description(dataclasses.replace(desc, base=(9.0, 9.0, 9.0)))
    with pytest.raises(ValueError, match="added mass and drag"):
        dynamics.true_arms([model, other])


def test_a_diverged_state_gives_nan_not_an_error():
    """As numpy's solve does: a batch with one diverged state steps the others."""
    model = CASES[2][1]
    s = states(model, (3,))
    x = np.concatenate((s["q"], s["dq"]), axis=-1)
    x[1, 0] = np.nan
    out = dynamics.step(x, s["tau"], s["u"], 1e-3, model)
    assert np.all(np.isnan(out[1])) and np.all(np.isfinite(out[[0, 2]]))
    close(out[[0, 2]], dynamics.reference_step(x[[0, 2]], s["tau"][[0, 2]], s["u"][[0, 2]],
                                               1e-3, model), "finite states")
