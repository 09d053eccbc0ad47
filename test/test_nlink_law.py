"""The n-link law (uw_arm_controller/nlink.py) by invariants: the regressor two ways, the
base parameters, the robust bound, and the Lyapunov function of (17) falling."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from numpy.testing import assert_allclose

from uw_arm_controller import nlink
from uw_arm_sim.experiment.arm_scenario import load_arm_scenario
from uw_arm_sim.model import arm, dynamics, linear_params
from uw_arm_sim.model.arm_files import load_description
from uw_arm_sim.model.sea import OceanParams

SHIPPED = ("paper", "vertical_two_link", "three_link")


def random_arm(rng: np.random.Generator, n: int, strip: bool = False) -> arm.ArmDescription:
    """A random 3-D arm with every hydrodynamic term on."""
    links = []
    for i in range(n):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        length = float(rng.uniform(0.2, 0.6))
        links.append(arm.Link(
            name=f"l{i + 1}", length=length, radius=0.04, mass=float(rng.uniform(1.0, 4.0)),
            centroid=(length / 2, *rng.uniform(-0.05, 0.05, 2)),
            inertia=(0.02, 0.03, 0.04, 0.001, 0.002, -0.001),
            origin=tuple(rng.uniform(-0.2, 0.4, 3)) if i else (0.0, 0.0, 0.0),
            rpy=tuple(rng.uniform(-1.0, 1.0, 3)), axis=tuple(axis),
            added_mass=(0.1, 1.0, 1.5), added_inertia=(0.0, 0.01, 0.02), volume=0.002,
            drag=float(rng.uniform(0.5, 5.0)), coulomb=0.3, viscous=0.2))
    return arm.ArmDescription(links=tuple(links), base=(0.1, -0.2, -3.0),
                              hydro_model="strip" if strip else "lumped", strip_points=3)


def constant(desc: arm.ArmDescription) -> arm.ArmDescription:
    """The same arm with no configuration-dependent scaling: the model Y matches exactly."""
    return dataclasses.replace(desc, links=tuple(dataclasses.replace(link, scale_joint=0)
                                                 for link in desc.links))


def models() -> list[tuple[str, arm.ArmModel]]:
    rng = np.random.default_rng(4)
    out = [(name, arm.model_from_description(constant(load_description(name))))
           for name in SHIPPED]
    out += [(f"random{n}{'s' if strip else ''}",
             arm.model_from_description(random_arm(rng, n, strip)))
            for n, strip in ((1, False), (2, False), (4, True), (6, False))]
    out.append(("one_link_default", arm.model_from_description(
        arm.ArmDescription(links=(arm.Link(drag=2.0),)))))
    return out


def right_hand_side(q, dq, du, ddu, model):
    """H u_r'' + C u_r' + G + F + D in still water, from the plant's dynamics."""
    fr = dynamics.frames(q, model)
    still = np.zeros(q.shape[:-1] + (model.n_points, 3))
    return (np.einsum("...ij,...j->...i", dynamics.inertia(q, model), ddu)
            + dynamics.coriolis_product(fr, dq, du) + dynamics.gravity(q, model)
            + dynamics.friction(dq, model) + dynamics.drag(q, dq, still, model))


@pytest.mark.parametrize("name,model", models(), ids=lambda v: v if isinstance(v, str) else "")
def test_regressor_times_parameters_is_the_dynamics(name, model):
    """Y theta = H u_r'' + C u_r' + G + F + D_m for random inputs, full and base (1e-11)."""
    rng = np.random.default_rng(7)
    q, dq, du, ddu = (rng.uniform(-2.0, 2.0, (16, model.dof)) for _ in range(4))
    expected = right_hand_side(q, dq, du, ddu, model)
    full = np.einsum("...ij,...j->...i", linear_params.full_regressor(q, dq, du, ddu, model),
                     linear_params.full_parameters(q, model))
    assert_allclose(full, expected, rtol=0, atol=1e-11)
    st = linear_params.structure(model)
    base = np.einsum("...ij,...j->...i", linear_params.regressor(q, dq, du, ddu, model, st),
                     linear_params.parameters(q, model, st))
    assert_allclose(base, expected, rtol=0, atol=1e-11)


@pytest.mark.parametrize("name,model", models(), ids=lambda v: v if isinstance(v, str) else "")
def test_base_parameters_are_identifiable_and_do_not_depend_on_the_samples(name, model):
    """The base regressor has full column rank; another seed finds the same parameters."""
    st = linear_params.structure(model)
    rng = np.random.default_rng(11)
    q, dq, du, ddu = (rng.uniform(-3.0, 3.0, (60, model.dof)) for _ in range(4))
    y = linear_params.regressor(q, dq, du, ddu, model, st).reshape(-1, len(st.names))
    assert np.linalg.matrix_rank(y) == len(st.names)
    assert linear_params.structure(model, seed=5).names == st.names
    # the dry initial estimates differ from the truth only where the water acts
    assert len(st.names) == st.n_base + st.n_drag + 2 * len(st.friction_joints)


def test_paper_arm_base_parameters_hold_the_papers_a1_a2_a3():
    """For the paper's arm (constant parameters) a1, a2, a3 of MODEL.md 5 are functions of the
    base parameters: H computed from them equals (33) with the true a."""
    from uw_arm_sim.model import paper_arm

    model = arm.model_from_description(arm.paper_description(configuration_dependent=False))
    st = linear_params.structure(model)
    assert st.n_base == 6 and st.n_drag == 2 and not st.friction_joints
    theta = linear_params.parameters(np.zeros(2), model, st)
    assert_allclose(theta[-2:], [1.17, 0.34], rtol=0, atol=1e-12)
    rng = np.random.default_rng(3)
    q = rng.uniform(-3, 3, (8, 2))
    a = paper_arm.actual_parameters(q, paper_arm.ArmParams(configuration_dependent=False))
    assert_allclose(dynamics.inertia(q, model), paper_arm.inertia_from_parameters(a, q),
                    rtol=0, atol=1e-12)


@pytest.mark.parametrize("name,model", models(), ids=lambda v: v if isinstance(v, str) else "")
def test_robust_bound_bounds_the_drag_of_the_water(name, model):
    """rho >= ||D(q, dq, u) - D_m(q, dq)|| (25), (28) for fluid speeds up to V_f."""
    rng = np.random.default_rng(13)
    st = linear_params.structure(model)
    v_f = 0.8
    for _ in range(20):
        q, dq = rng.uniform(-2.0, 2.0, (2, 32, model.dof))
        u = rng.normal(size=(32, model.n_points, 3))
        u *= v_f * rng.uniform(0.0, 1.0, (32, model.n_points, 1)) / np.linalg.norm(
            u, axis=-1, keepdims=True)
        d_wc = dynamics.drag(q, dq, u, model) - dynamics.drag(q, dq, 0.0 * u, model)
        b = linear_params.parameters(q, model, st)[..., st.n_base:st.n_base + st.n_drag]
        rho = nlink.robust_bound(q, dq, b, model, v_f)
        assert np.all(np.linalg.norm(d_wc, axis=-1) <= rho * (1 + 1e-12) + 1e-12)
    # and the bound is not vacuous: the worst fluid comes within a factor of the bound
    assert np.max(np.linalg.norm(d_wc, axis=-1) / np.maximum(rho, 1e-300)) > 0.05


def lyapunov(t, x, theta_hat, theta, model, st, p):
    """V = 1/2 s^T H s + 1/2 theta~^T Gamma^-1 theta~ (17)."""
    n = model.dof
    q, dq = x[:n], x[n:]
    _, _, s = nlink.reference(t, q, dq, p)
    err = theta_hat - theta
    return 0.5 * s @ dynamics.inertia(q, model) @ s + 0.5 * np.sum(err**2 / nlink.gains(st, p))


@pytest.mark.parametrize("name", ["vertical_two_link", "three_link"])
@pytest.mark.parametrize("gains", ["paper", "pose"])
def test_lyapunov_function_falls_in_still_water(name, gains):
    """With the model's structure exact (constant parameters), still water and no robust term,
    dV/dt = -s^T K_D(q) s (24): V never rises beyond the integration error, and what it loses
    equals the integral of s^T K_D(q) s (to 2 %). ``pose``: K_D(q) = diag(K_D) + lambda H0(q)
    and one gain per parameter (seeded), which the argument allows as well."""
    sc = load_arm_scenario(f"config/{name}.yaml", mode="adaptive")
    model = arm.model_from_description(constant(sc.description))
    st = linear_params.structure(model)
    p = sc.controller
    if gains == "pose":
        p = dataclasses.replace(p, K_D=tuple(0.2 * np.asarray(p.K_D)), damping_rate=40.0,
                                gamma_scale=tuple(np.random.default_rng(2).uniform(
                                    0.3, 3.0, len(st.names))))
    n, dt = model.dof, 2e-4
    x = np.zeros(2 * n)
    theta = linear_params.parameters(x[:n], model, st)
    theta_hat = linear_params.parameters(x[:n], model, st, dry=True)
    still = np.zeros((model.n_points, 3))
    values, dissipated = [], [0.0]
    for k in range(2500):
        t = k * dt
        values.append(lyapunov(t, x, theta_hat, theta, model, st, p))
        s = nlink.reference(t, x[:n], x[n:], p)[2]
        k_d = np.diag(p.K_D) + p.damping_rate * nlink.nominal_inertia(x[:n], model)
        dissipated.append(dissipated[-1] + dt * s @ k_d @ s)
        tau, theta_next = nlink.step(theta_hat, t, x[:n], x[n:], dt, model, st, p)
        x, theta_hat = dynamics.step(x, tau, still, dt, model), theta_next
    values = np.array(values)
    assert np.max(np.diff(values)) <= 1e-4 * values[0]
    loss = values[0] - values[-1]
    assert loss > 0.01 * values[0]
    assert_allclose(loss, dissipated[-2], rtol=0.02)


def test_true_model_holds_the_actual_parameters_and_adds_the_robust_term():
    """true_model: the law on the plant's actual parameters at q (held_estimates), no
    update; its torque is adaptive_robust's on those estimates."""
    sc = load_arm_scenario("config/three_link.yaml")
    model, n = sc.model, sc.description.dof
    st = linear_params.structure(model)
    rng = np.random.default_rng(8)
    q, dq = rng.uniform(-1.0, 1.0, (2, n))
    dry = linear_params.parameters(q, model, st, dry=True)
    p = dataclasses.replace(sc.controller, mode="true_model")
    theta = nlink.held_estimates(dry, q, model, st, p)
    assert_allclose(theta, linear_params.parameters(q, model, st), rtol=1e-15, atol=0)
    tau, d_theta = nlink.control(0.3, q, dq, theta, model, st, p)
    tau_ar, _ = nlink.control(0.3, q, dq, theta, model, st,
                              dataclasses.replace(p, mode="adaptive_robust"))
    assert np.all(d_theta == 0.0)
    assert_allclose(tau, tau_ar, rtol=0, atol=1e-12 * np.max(np.abs(tau_ar)))
    held = nlink.held_estimates(dry, q, model, st, dataclasses.replace(p, mode="baseline"))
    assert held is dry


def test_shipped_arms_with_adaptation_track_better_than_without():
    """A short run of the vertical arm: adaptive-robust beats the held dry estimates."""
    errors = {}
    for mode in ("adaptive_robust", "baseline"):
        sc = load_arm_scenario("config/vertical_two_link.yaml", mode=mode)
        sc = dataclasses.replace(sc, run=dataclasses.replace(sc.run, steps=1000))
        from uw_arm_sim.experiment import arm_loop

        out = arm_loop.simulate(sc)
        errors[mode] = np.sqrt(np.mean(np.sum((out["ee"] - out["ee_d"]) ** 2, axis=-1)))
    assert errors["adaptive_robust"] < 0.8 * errors["baseline"]


def test_the_update_is_projected_on_the_box_of_the_estimates():
    """theta^_{k+1} = clip(theta^_k + dt dtheta^/dt, theta_min, theta_max): within the box
    the plain update, outside it the nearest bound; () is no box."""
    sc = load_arm_scenario("config/vertical_two_link.yaml", mode="adaptive")
    model, st, p = sc.model, linear_params.structure(sc.model), sc.controller
    rng = np.random.default_rng(9)
    q, dq = rng.uniform(-1.0, 1.0, (2, 2))
    theta = linear_params.parameters(q, model, st, dry=True)
    _, free = nlink.step(theta, 0.4, q, dq, 0.05, model, st, p)
    moved = free != theta
    assert np.any(moved)
    half = 0.5 * np.abs(free - theta)
    boxed = dataclasses.replace(p, theta_min=tuple(theta - half), theta_max=tuple(theta + half))
    _, clipped = nlink.step(theta, 0.4, q, dq, 0.05, model, st, boxed)
    assert_allclose(clipped[moved], (theta + np.sign(free - theta) * half)[moved], rtol=1e-15)
    wide = dataclasses.replace(p, theta_min=tuple(theta - 1e3), theta_max=tuple(theta + 1e3))
    assert_allclose(nlink.step(theta, 0.4, q, dq, 0.05, model, st, wide)[1], free, rtol=1e-15)


def test_the_derived_box_holds_the_nominal_and_the_described_arm():
    desc = load_description("four_link")
    p = nlink.nlink_controller({}, desc, OceanParams())
    model = arm.model_from_description(desc)
    st = linear_params.structure(model)
    lo, hi = np.array(p.theta_min), np.array(p.theta_max)
    for theta in (linear_params.parameters(np.zeros(4), model, st, dry=True),
                  linear_params.parameters(np.zeros(4), model, st)):
        assert np.all((lo <= theta) & (theta <= hi))
    assert nlink.nlink_controller({"gamma_drag": 1.0}, desc, OceanParams()).theta_min == ()


def test_controller_params_refuse_bad_values():
    good = dict(K=(1.0, 1.0), K_D=(1.0, 1.0), amplitude=(0.1, 0.1))
    nlink.NLinkControllerParams(**good)
    nlink.NLinkControllerParams(**{**good, "K_D": (0.0, 0.0), "damping_rate": 5.0})
    for change, word in ((dict(K_D=(1.0,)), "K_D"), (dict(K=(1.0, -1.0)), "K"),
                         (dict(K_D=(0.0, 1.0)), "positive definite"),
                         (dict(damping_rate=-1.0), "damping_rate"),
                         (dict(gamma_scale=(1.0, 0.0)), "gamma_scale"),
                         (dict(theta_min=(1.0,), theta_max=(0.0,)), "theta_min"),
                         (dict(theta_min=(1.0,)), "theta_min"),
                         (dict(mode="fast"), "mode"), (dict(gamma_drag=0.0), "gamma_drag"),
                         (dict(eps=float("nan")), "eps"), (dict(amplitude=(1.0,)), "amplitude"),
                         (dict(fluid_speed_bound=-1.0), "fluid_speed_bound")):
        with pytest.raises(ValueError, match=word):
            nlink.NLinkControllerParams(**{**good, **change})


def _gamma_distance(theta: np.ndarray, target: np.ndarray, gamma: np.ndarray) -> float:
    """|theta - target| in the metric Gamma^-1 (the parameter part of the V of (17))."""
    return float(np.sum((theta - target) ** 2 / gamma))


def test_the_composite_update_moves_toward_the_torque_and_never_past_it():
    """Where the last step's torque is the arm's own (tau = W theta, no water), each
    composite step lowers the prediction error |e~| and the distance to theta in the
    metric Gamma^-1 (the normalized step does not overshoot, whatever kappa)."""
    desc = load_description("four_link")
    model = arm.model_from_description(desc)
    st = linear_params.structure(model)
    p = dataclasses.replace(nlink.nlink_controller({}, desc, OceanParams()), mode="adaptive",
                            inertia_ratio_min=0.0, inertia_ratio_max=np.inf)
    gamma = nlink.gains(st, p)
    rng = np.random.default_rng(3)
    q, dq, dq_prev = rng.uniform(-1.0, 1.0, (3, 4))
    truth = linear_params.parameters(q, model, st)
    w = linear_params.regressor(q, dq, dq, (dq - dq_prev) / 1e-3, model, st)
    previous = (dq_prev, w @ truth)
    theta = np.clip(linear_params.parameters(q, model, st, dry=True), p.theta_min, p.theta_max)
    for kappa in (p.prediction_gain, 1e3 * p.prediction_gain):
        pk = dataclasses.replace(p, prediction_gain=kappa)
        before = theta
        for _ in range(5):
            after = nlink.refine(before, before, q, dq, previous, 1e-3, model, st, pk)
            assert np.linalg.norm(w @ after - previous[1]) < np.linalg.norm(
                w @ before - previous[1])
            assert _gamma_distance(after, truth, gamma) <= _gamma_distance(
                before, truth, gamma) * (1 + 1e-12)
            before = after


def test_the_inertia_projection_puts_h_hat_in_its_band_and_nearer_the_arm():
    """Estimates whose H^ leaves the band (indefinite, or many times H*) are put in it
    by the steps at one q, each step no farther from the arm's parameters in the
    metric Gamma^-1 (the band holds the arm: a projection on a convex set that holds
    it); the estimates that do not make H (weights, drag, friction) do not move."""
    desc = load_description("four_link")
    model = arm.model_from_description(desc)
    st = linear_params.structure(model)
    p = dataclasses.replace(nlink.nlink_controller({}, desc, OceanParams()), mode="adaptive",
                            theta_min=(), theta_max=())
    gamma = nlink.gains(st, p)
    rng = np.random.default_rng(4)
    q, dq = rng.uniform(-1.0, 1.0, (2, 4))
    truth = linear_params.parameters(q, model, st)
    nominal = linear_params.parameters(q, model, st, dry=True)
    inertial = (np.arange(len(truth)) < st.n_base) & (st.columns % 25 < 21)
    h0 = nlink.nominal_inertia(q, model)

    def ratios(theta: np.ndarray) -> np.ndarray:
        h_hat = h0 + nlink._inertia_of(np.where(inertial, theta - nominal, 0.0), q, model, st)
        return np.linalg.eigvals(np.linalg.solve(h0, h_hat)).real

    assert_allclose(np.sort(ratios(truth)), np.sort(np.linalg.eigvals(np.linalg.solve(
        h0, dynamics.inertia(q, model))).real), rtol=1e-9)  # H of the estimates is H*
    assert np.all(ratios(truth) >= p.inertia_ratio_min)
    assert np.all(ratios(truth) <= p.inertia_ratio_max)
    for sign in (-1.0, 1.0):  # H^ indefinite; H^ far above H*
        theta = nominal + np.where(inertial, sign * 8.0 * np.abs(truth - nominal)
                                   + rng.normal(size=truth.shape) * np.abs(nominal), 0.0)
        r = ratios(theta)
        assert np.min(r) < p.inertia_ratio_min or np.max(r) > p.inertia_ratio_max
        for _ in range(100):
            after = nlink.refine(theta, theta, q, dq, None, 1e-3, model, st, p)
            assert _gamma_distance(after, truth, gamma) <= _gamma_distance(
                theta, truth, gamma) * (1 + 1e-12)
            theta = after
        # on the band to 1e-4 of its edges: each pass puts one eigenvalue on its edge,
        # two active edges converge as alternating projections do (2e-7 at 100 steps)
        r = ratios(theta)
        assert np.min(r) >= p.inertia_ratio_min * (1 - 1e-4)
        assert np.max(r) <= p.inertia_ratio_max * (1 + 1e-4)
        assert_allclose(theta[~inertial], nominal[~inertial], rtol=0, atol=0)
