"""Invariants of the n-link undersea arm (uw_arm_sim.model.arm and .dynamics; issue 4).

With the fluid on (added mass, buoyancy, drag, friction; lumped and strip; the paper
case and random 3-D arms): H* symmetric positive definite, C* the Christoffel
factorization of H* (checked by finite differences of H*), G* the gradient of U,
energy conserved by RK4 without drag, friction and torque, and never rising with them;
the paper case equal to uw_arm_sim.model.paper_arm; added mass ten times the dry mass stable
(and why: the same added mass applied as a force from the last acceleration is not);
strip theory; parsing of descriptions.

Derivatives by finite differences are the fourth-order central rule, step 1e-3; their
tolerance is 1e-9 of the size of H (times sum |dq| where dq multiplies it) or of G*
(measured: up to 5e-11 of it).
"""
from __future__ import annotations

import copy
import math
from dataclasses import replace

import numpy as np
import pytest
import yaml
from numpy.testing import assert_allclose
from scipy.integrate import quad_vec

from uw_arm_sim.model import arm, dynamics, paper_arm

DT = 1e-3
FD = 1e-3  #: step of the fourth-order central difference
FD_TOL = 1e-9  #: relative to the size of what is differentiated


# -- arms --------------------------------------------------------------------------------


def _unit(rng: np.random.Generator) -> np.ndarray:
    v = rng.normal(size=3)
    return v / np.linalg.norm(v)


def random_arm(seed: int, n: int, hydro_model: str = "lumped", strip_points: int = 5,
               **arm_kw) -> arm.ArmDescription:
    """A random 3-D arm in water: random joint placements and axes, full inertias,
    anisotropic added mass, buoyancy off the centroid, drag at a random point (lumped)
    or along the link (strip), friction; the last link's added mass scales with
    cos q_j of a random joint j (kept small enough that M_RB - M_A stays > 0)."""
    rng = np.random.default_rng(seed)
    links = []
    for i in range(n):
        length, mass = rng.uniform(0.2, 0.6), rng.uniform(0.5, 3.0)
        a = rng.normal(size=(3, 3))
        inertia = 0.02 * a @ a.T + 0.01 * np.eye(3)
        scaled = i == n - 1
        added = 0.05 if scaled else 0.8
        links.append(arm.Link(
            name=f"link{i + 1}", length=length, radius=0.04, mass=mass,
            centroid=tuple(rng.uniform(-0.2, 0.5, 3)),
            inertia=(inertia[0, 0], inertia[1, 1], inertia[2, 2], inertia[0, 1],
                     inertia[0, 2], inertia[1, 2]),
            origin=tuple(rng.uniform(-0.4, 0.4, 3)),
            rpy=tuple(rng.uniform(-math.pi, math.pi, 3)), axis=tuple(_unit(rng)),
            added_mass=tuple(rng.uniform(0.0, added * mass, 3)),
            added_inertia=tuple(rng.uniform(0.0, 0.004, 3)),
            volume=rng.uniform(0.2, 1.3) * mass / 1025.0,
            buoyancy_centre=tuple(rng.uniform(-0.1, 0.4, 3)),
            drag=rng.uniform(0.2, 2.0), drag_point=tuple(rng.uniform(-0.1, 0.5, 3)),
            coulomb=rng.uniform(0.0, 0.3), viscous=rng.uniform(0.0, 0.3),
            scale_joint=int(rng.integers(1, n + 1)) if scaled else 0))
    kw = dict(base=tuple(rng.uniform(-1.0, 1.0, 3)),
              base_rpy=tuple(rng.uniform(-math.pi, math.pi, 3)),
              gravity=tuple(9.8 * _unit(rng)), hydro_model=hydro_model,
              strip_points=strip_points)
    kw.update(arm_kw)
    desc = arm.ArmDescription(name=f"random{n}_{hydro_model}", links=tuple(links), **kw)
    model = arm.model_from_description(desc)
    for i, link in enumerate(desc.links):
        if link.scale_joint:  # M_RB + cos(q_j) M_A > 0 for every q_j
            assert np.linalg.eigvalsh(model.rigid_inertia[i] - model.added_inertia[i]).min() > 0
    return desc


def vertical_arm(seed: int, n: int = 4, added: float = 0.8, **link_kw) -> arm.ArmDescription:
    """A random n-link arm in the vertical x-z plane (joint axes along y, gravity -z) with
    buoyancy (some links heavier than water, some lighter), anisotropic added mass and
    link n's added mass scaled by cos q2; no drag or friction unless ``link_kw`` says."""
    rng = np.random.default_rng(seed)
    links: list[arm.Link] = []
    for i in range(n):
        length, mass = rng.uniform(0.25, 0.5), rng.uniform(1.0, 4.0)
        links.append(arm.Link(
            name=f"link{i + 1}", length=length, mass=mass,
            centroid=(rng.uniform(0.3, 0.7) * length, 0.0, rng.uniform(-0.02, 0.02)),
            inertia=(0.002, mass * length**2 / 12, mass * length**2 / 12),
            origin=(links[-1].length if links else 0.0, 0.0, 0.0),
            rpy=(0.0, rng.uniform(-0.5, 0.5) if i else 0.0, 0.0), axis=(0.0, 1.0, 0.0),
            added_mass=tuple(rng.uniform(0.0, added * mass, 3)),
            added_inertia=tuple(rng.uniform(0.0, 0.001, 3)),
            volume=rng.uniform(0.3, 1.3) * mass / 1025.0, buoyancy_centre=(length / 2, 0, 0),
            scale_joint=2 if i == n - 1 and n >= 2 else 0, **link_kw))
    return arm.ArmDescription(name=f"vertical{n}", links=tuple(links), base=(0.0, 0.0, -3.0))


def without_losses(desc: arm.ArmDescription) -> arm.ArmDescription:
    """The description with no drag and no friction."""
    return replace(desc, links=tuple(replace(link, drag=0.0, coulomb=0.0, viscous=0.0)
                                     for link in desc.links))


DESCRIPTIONS = {
    "paper": arm.paper_description(),
    "paper_constant": arm.paper_description(configuration_dependent=False),
    "paper_strip": arm.paper_description("strip"),
    "random3": random_arm(3, 3),
    "random5_strip": random_arm(5, 5, "strip", 4),
    "random7": random_arm(7, 7),
    "vertical4": vertical_arm(4),
}
ALL = pytest.mark.parametrize("name", list(DESCRIPTIONS))
MODELS: dict[str, arm.ArmModel] = {}


def _model(name: str) -> arm.ArmModel:
    if name not in MODELS:
        MODELS[name] = arm.model_from_description(DESCRIPTIONS[name])
    return MODELS[name]


def _states(seed: int, n: int, count: int = 5, speed: float = 1.5) -> list[tuple]:
    rng = np.random.default_rng(seed)
    return [(rng.uniform(-math.pi, math.pi, n), rng.uniform(-speed, speed, n))
            for _ in range(count)]


def _gradient(f, q: np.ndarray) -> np.ndarray:
    """df/dq_k by the fourth-order central difference, stacked along a new first axis."""
    def d(e: np.ndarray) -> np.ndarray:
        return (f(q - 2 * FD * e) - 8 * f(q - FD * e) + 8 * f(q + FD * e)
                - f(q + 2 * FD * e)) / (12 * FD)
    return np.array([d(e) for e in np.eye(len(q))])


def _dh_dq(q: np.ndarray, model: arm.ArmModel) -> np.ndarray:
    """dH/dq_k, (k, i, j)."""
    return _gradient(lambda x: dynamics.inertia(x, model), q)


# -- 2. invariants with the fluid on -------------------------------------------------------


@ALL
def test_inertia_symmetric_positive_definite(name: str) -> None:
    model = _model(name)
    q = np.random.default_rng(1).uniform(-math.pi, math.pi, (500, model.dof))
    h = dynamics.inertia(q, model)
    scale = np.abs(h).max()
    assert_allclose(h, np.swapaxes(h, -1, -2), rtol=0, atol=1e-13 * scale)  # measured 3e-15
    eig = np.linalg.eigvalsh(h)
    assert eig.min() > 1e-4 * eig.max(), eig.min()  # measured: > 7e-4 of it


@ALL
def test_coriolis_is_christoffel(name: str) -> None:
    """dH/dt - 2C skew; C_ij = sum_k Gamma_ijk dq_k with Gamma_ijk = 1/2 (dH_ij/dq_k +
    dH_ik/dq_j - dH_jk/dq_i); C(q, x) y = C(q, y) x; C dq = dH/dt dq - 1/2 d(dq^T H dq)/dq."""
    model = _model(name)
    rng = np.random.default_rng(2)
    for q, dq in _states(3, model.dof):
        dh = _dh_dq(q, model)  # dh[k, i, j] = dH_ij / dq_k
        tol = FD_TOL * np.abs(dynamics.inertia(q, model)).max() * max(1.0, np.abs(dq).sum())
        h_dot = np.einsum("kij,k->ij", dh, dq)
        c = dynamics.coriolis(q, dq, model)
        n = h_dot - 2.0 * c
        assert_allclose(n + n.T, 0.0, rtol=0, atol=tol)
        gamma = 0.5 * (np.transpose(dh, (1, 2, 0)) + np.transpose(dh, (1, 0, 2)) - dh)
        assert_allclose(c, np.einsum("ijk,k->ij", gamma, dq), rtol=0, atol=tol)
        second = h_dot @ dq - 0.5 * np.einsum("i,kij,j->k", dq, dh, dq)
        fr = dynamics.frames(q, model)
        assert_allclose(dynamics.coriolis_product(fr, dq, dq), second, rtol=0,
                        atol=tol * max(1.0, np.abs(dq).sum()))
        x, y = rng.normal(size=(2, model.dof))
        assert_allclose(dynamics.coriolis_product(fr, x, y), dynamics.coriolis_product(fr, y, x),
                        rtol=0, atol=1e-13)  # measured 1e-15
        assert_allclose(c @ dq, dynamics.coriolis_product(fr, dq, dq), rtol=0, atol=1e-13)


@ALL
def test_gravity_is_gradient_of_potential(name: str) -> None:
    """G* = dU/dq, U = -g . sum (m_i - rho V_i) x_i with buoyancy at its own centre."""
    model = _model(name)
    for q, _ in _states(4, model.dof):
        grad = _gradient(lambda x: dynamics.potential_energy(x, model), q)
        g = dynamics.gravity(q, model)
        assert_allclose(g, grad, rtol=0, atol=FD_TOL * max(1.0, np.abs(g).max()))


def test_potential_energy_weighs_mass_less_buoyancy() -> None:
    """U from the centroids and buoyancy centres directly (not through the first moments)."""
    desc = DESCRIPTIONS["random5_strip"]
    model = _model("random5_strip")
    for q, _ in _states(5, model.dof):
        fr = dynamics.frames(q, model)
        u = 0.0
        for i, link in enumerate(desc.links):
            x_c = fr.origin[i] + fr.rotation[i] @ np.array(link.centroid)
            x_b = fr.origin[i] + fr.rotation[i] @ np.array(link.buoyancy_centre)
            u -= np.dot(desc.gravity, link.mass * x_c - desc.fluid_density * link.volume * x_b)
        assert_allclose(dynamics.potential_energy(q, model), u, rtol=1e-13)


@pytest.mark.parametrize("name", ["paper", "random5_strip", "random7"])
def test_batched_equals_one_by_one(name: str) -> None:
    """Every function on a (2, 3)-batch equals the same function on each arm state."""
    model = _model(name)
    rng = np.random.default_rng(6)
    n, p = model.dof, model.n_points
    q, dq, tau = (rng.uniform(-2.0, 2.0, (2, 3, n)) for _ in range(3))
    u = rng.uniform(-1.0, 1.0, (2, 3, p, 3))
    x = np.concatenate((q, dq), axis=-1)
    batched = {
        "H": dynamics.inertia(q, model), "C": dynamics.coriolis(q, dq, model),
        "G": dynamics.gravity(q, model), "D": dynamics.drag(q, dq, u, model),
        "ddq": dynamics.joint_acceleration(q, dq, tau, u, model),
        "x": dynamics.step(x, tau, u, DT, model), "T": dynamics.kinetic_energy(q, dq, model),
        "U": dynamics.potential_energy(q, model), "ee": dynamics.end_effector(q, model),
        "points": dynamics.hydro_points(q, model), "F": dynamics.friction(dq, model),
    }
    for a in range(2):
        for b in range(3):
            one = {
                "H": dynamics.inertia(q[a, b], model),
                "C": dynamics.coriolis(q[a, b], dq[a, b], model),
                "G": dynamics.gravity(q[a, b], model),
                "D": dynamics.drag(q[a, b], dq[a, b], u[a, b], model),
                "ddq": dynamics.joint_acceleration(q[a, b], dq[a, b], tau[a, b], u[a, b], model),
                "x": dynamics.step(x[a, b], tau[a, b], u[a, b], DT, model),
                "T": dynamics.kinetic_energy(q[a, b], dq[a, b], model),
                "U": dynamics.potential_energy(q[a, b], model),
                "ee": dynamics.end_effector(q[a, b], model),
                "points": dynamics.hydro_points(q[a, b], model),
                "F": dynamics.friction(dq[a, b], model),
            }
            for key, value in one.items():
                assert_allclose(batched[key][a, b], value, rtol=1e-13, atol=1e-13, err_msg=key)


def test_losses_take_energy_out() -> None:
    """dq . (F + D) >= 0 in still water: friction and drag only dissipate (instantaneous)."""
    for name in ("paper", "random5_strip", "random7"):
        model = _model(name)
        rng = np.random.default_rng(7)
        q, dq = rng.uniform(-3.0, 3.0, (2, 1000, model.dof))
        still = np.zeros((1000, model.n_points, 3))
        power = np.einsum("...i,...i->...", dq, dynamics.friction(dq, model)
                          + dynamics.drag(q, dq, still, model))
        assert power.min() >= 0.0, name


def _energy(x: np.ndarray, model: arm.ArmModel) -> np.ndarray:
    n = model.dof
    return (dynamics.kinetic_energy(x[..., :n], x[..., n:], model)
            + dynamics.potential_energy(x[..., :n], model))


def simulate(model: arm.ArmModel, x0: np.ndarray, seconds: float,
             torque=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """RK4 in still water from x0 (B, 2n); torque(k) -> (B, n) held over step k (default 0).
    Returns the states (steps + 1, B, 2n), T + U and the work of the torques, (steps + 1, B)."""
    steps = round(seconds / DT)
    batch, n = x0.shape[0], model.dof
    still = np.zeros((batch, model.n_points, 3))
    xs, work = [x0], [np.zeros(batch)]
    x = x0
    for k in range(steps):
        tau = np.zeros((batch, n)) if torque is None else torque(k)
        x_next = dynamics.step(x, tau, still, DT, model)
        # tau is held over the step: its work is exactly tau . (q_{k+1} - q_k)
        work.append(work[-1] + np.einsum("bi,bi->b", tau, x_next[:, :n] - x[:, :n]))
        xs.append(x_next)
        x = x_next
    states = np.array(xs)
    return states, _energy(states, model), np.array(work)


def _initial(seed: int, n: int, count: int, speed: float) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.concatenate((rng.uniform(-math.pi, math.pi, (count, n)),
                           rng.uniform(-speed, speed, (count, n))), axis=1)


@pytest.mark.parametrize(("desc", "seconds", "tol"), [
    (without_losses(arm.paper_description(configuration_dependent=True)), 1.0, 1e-10),
    (vertical_arm(4), 2.0, 1e-7)], ids=["paper_configuration_dependent", "vertical4_buoyancy"])
def test_energy_conserved_without_losses(desc: arm.ArmDescription, seconds: float,
                                         tol: float) -> None:
    """T + U is constant to tol (relative to the largest T) over 1 s (paper: its
    configuration-dependent added mass; no potential) or 2 s (a 4-link arm in a vertical
    plane: gravity, buoyancy, anisotropic added mass scaled by cos q2) of RK4 at 1 ms,
    no drag, friction or torque. Measured drift: paper 4e-12, vertical 1.1e-8 (a wrong
    Christoffel term for the scaled added mass gives 1e-2)."""
    model = arm.model_from_description(desc)
    states, energy, _ = simulate(model, _initial(8, model.dof, 3, 2.0), seconds)
    kinetic = dynamics.kinetic_energy(states[..., :model.dof], states[..., model.dof:], model)
    drift = np.abs(energy - energy[0]).max(axis=0) / kinetic.max(axis=0)
    assert drift.max() < tol, drift
    # the runs did something: in each, some joint turned by more than 0.4 rad
    assert np.ptp(states[..., :model.dof], axis=0).max(axis=-1).min() > 0.4


def test_energy_never_rises_with_drag_and_friction() -> None:
    """The paper arm with its drag, and friction added, in still water, no torque: T + U
    falls at every step (up to 1e-12 of T(0) per step, far above RK4's per-step error)."""
    desc = arm.paper_description()
    desc = replace(desc, links=tuple(replace(link, coulomb=0.2, viscous=0.1)
                                     for link in desc.links))
    model = arm.model_from_description(desc)
    states, energy, _ = simulate(model, _initial(9, 2, 3, 3.0), 0.5)
    rises = np.diff(energy, axis=0)
    assert rises.max() <= 1e-12 * energy[0].max(), rises.max()
    assert np.all(energy[-1] < 0.5 * energy[0])  # it is not conserved: it is dissipated


# -- the paper case as a description equals uw_arm_sim.model.paper_arm --------------------


@pytest.mark.parametrize("configuration_dependent", [True, False])
def test_paper_description_equals_plant(configuration_dependent: bool) -> None:
    """inertia, coriolis, drag (fluid with u_z = 0), joint_acceleration, step, points, to
    1e-12; gravity is zero (vertical axes)."""
    model = arm.model_from_description(
        arm.paper_description(configuration_dependent=configuration_dependent))
    params = paper_arm.ArmParams(configuration_dependent=configuration_dependent)
    rng = np.random.default_rng(10)
    count = 200
    q = rng.uniform(-math.pi, math.pi, (count, 2))
    dq, tau = rng.uniform(-2.0, 2.0, (2, count, 2))
    u = rng.uniform(-1.0, 1.0, (count, 2, 3))
    u[..., 2] = 0.0
    x = np.concatenate((q, dq), axis=1)
    pairs = [
        (dynamics.inertia(q, model), paper_arm.inertia(q, params)),
        (dynamics.coriolis(q, dq, model), paper_arm.coriolis(q, dq, params)),
        (dynamics.drag(q, dq, u, model), paper_arm.drag(q, dq, u, params)),
        (dynamics.joint_acceleration(q, dq, tau, u, model),
         paper_arm.joint_acceleration(q, dq, tau, u, params)),
        (dynamics.step(x, tau, u, DT, model), paper_arm.step(x, tau, u, DT, params)),
        (dynamics.kinetic_energy(q, dq, model), paper_arm.kinetic_energy(q, dq, params)),
        (dynamics.hydro_points(q, model), paper_arm.hydro_points(q, params)),
        (dynamics.centroids(q, model), paper_arm.centroids(q, params)),
        (dynamics.end_effector(q, model), paper_arm.end_effector(q, params)),
        (dynamics.gravity(q, model), np.zeros((count, 2))),
    ]
    for i, (ours, theirs) in enumerate(pairs):
        assert_allclose(ours, theirs, rtol=0, atol=1e-12, err_msg=f"pair {i}")
    # a run of 100 steps with torques, in a current, stays together too
    xa = xb = np.zeros(4)
    current = np.tile([0.5, 0.1, 0.0], (2, 1))
    for k in range(100):
        tau_k = np.array([20.0 * math.sin(3e-3 * k), -8.0 * math.cos(5e-3 * k)])
        xa = dynamics.step(xa, tau_k, current, DT, model)
        xb = paper_arm.step(xb, tau_k, current, DT, params)
    assert_allclose(xa, xb, rtol=0, atol=1e-12)


def test_vertical_flow_changes_only_the_3d_model() -> None:
    """The 3-D cross-flow includes the water's z velocity, the paper's in-plane normal does
    not: with u_z != 0 paper_arm.drag is unchanged, and dynamics.drag is
    sum J_in^T b v_n sqrt(v_n^2 + u_z^2), v_n = n . (dp - u)."""
    model = arm.model_from_description(arm.paper_description())
    params = paper_arm.ArmParams()
    rng = np.random.default_rng(11)
    q = rng.uniform(-math.pi, math.pi, (200, 2))
    dq = rng.uniform(-2.0, 2.0, (200, 2))
    flat = rng.uniform(-1.0, 1.0, (200, 2, 3))
    flat[..., 2] = 0.0
    lifted = flat.copy()
    lifted[..., 2] = rng.uniform(0.2, 1.0, (200, 2)) * rng.choice([-1.0, 1.0], (200, 2))
    # Exact: paper_arm.drag never reads u_z (its normals have no z part), so both calls
    # make the same operations on the same numbers.
    assert_allclose(paper_arm.drag(q, dq, lifted, params), paper_arm.drag(q, dq, flat, params),
                    rtol=0, atol=0)
    d_flat, d_lifted = dynamics.drag(q, dq, flat, model), dynamics.drag(q, dq, lifted, model)
    assert np.abs(d_lifted - d_flat).max(axis=-1).min() > 1e-5  # every sample changed
    jn = paper_arm.normal_jacobian(q, params)
    v_n = (np.einsum("kij,kj->ki", jn, dq)
           - np.einsum("kia,kia->ki", paper_arm.link_normals(q), lifted))
    b = paper_arm.actual_parameters(q, params)[:, 3:]
    expected = np.einsum("kij,ki->kj", jn, b * v_n * np.hypot(v_n, lifted[..., 2]))
    assert_allclose(d_lifted, expected, rtol=0, atol=1e-12)


# -- 3. added mass ten times the dry mass --------------------------------------------------


def heavy_water_arm(drag: float = 0.0, coulomb: float = 0.0,
                    viscous: float = 0.0) -> arm.ArmDescription:
    """Two links in a vertical plane, added mass 10 m_i across the link (1 m_i along it),
    added inertia 10 times the rigid inertia, buoyancy 80 % of the weight."""
    links = []
    for i, (length, mass) in enumerate(((0.6, 3.0), (0.5, 2.0))):
        inertia = (0.001, mass * length**2 / 12, mass * length**2 / 12)
        links.append(arm.Link(
            name=f"link{i + 1}", length=length, mass=mass, centroid=(length / 2, 0.0, 0.01),
            inertia=inertia, origin=(0.6 if i else 0.0, 0.0, 0.0), axis=(0.0, 1.0, 0.0),
            added_mass=(mass, 10.0 * mass, 10.0 * mass),
            added_inertia=tuple(10.0 * v for v in inertia),
            volume=0.8 * mass / 1025.0, drag=drag, coulomb=coulomb, viscous=viscous))
    return arm.ArmDescription(name="heavy_water", links=tuple(links), base=(0.0, 0.0, -3.0))


HEAVY_X0 = np.array([[0.7, -1.2, 1.5, -2.0], [-0.4, 2.0, 0.0, 1.0]])


def _heavy_torque(k: int) -> np.ndarray:
    """Row 0: no torque; row 1: a torque profile (two sines), N m."""
    t = k * DT
    return np.array([[0.0, 0.0], [3.0 * math.sin(2.0 * t), 1.5 * math.sin(5.0 * t + 1.0)]])


def test_heavy_added_mass_stable_and_conserving() -> None:
    """Added mass 10x the dry mass, gravity and buoyancy, 5 s of RK4 at 1 ms: bounded, and
    T + U - (work of the torques) constant to 1e-6 of the largest T, with no torque from a
    non-zero velocity and with a torque profile (measured: 8e-12 for both)."""
    model = arm.model_from_description(heavy_water_arm())
    states, energy, work = simulate(model, HEAVY_X0, 5.0, _heavy_torque)
    assert np.all(np.isfinite(states)) and np.abs(states[..., 2:]).max() < 10.0
    kinetic = dynamics.kinetic_energy(states[..., :2], states[..., 2:], model)
    drift = np.abs(energy - work - energy[0]).max(axis=0) / kinetic.max(axis=0)
    assert drift.max() < 1e-6, drift
    assert np.ptp(states[:, 0, 0]) > 0.5  # it swung


def test_heavy_added_mass_with_drag_and_friction_loses_energy() -> None:
    """The same arm with drag and friction, 5 s: T + U - work falls at every step (up to
    1e-12 of T(0); measured: it falls by at least 1.6e-5 J every step), and the unforced
    arm loses most of what it had above rest."""
    model = arm.model_from_description(heavy_water_arm(drag=2.0, coulomb=0.1, viscous=0.2))
    states, energy, work = simulate(model, HEAVY_X0, 5.0, _heavy_torque)
    assert np.all(np.isfinite(states)) and np.abs(states[..., 2:]).max() < 10.0
    kinetic0 = dynamics.kinetic_energy(HEAVY_X0[:, :2], HEAVY_X0[:, 2:], model)
    rises = np.diff(energy - work, axis=0)
    assert rises.max() <= 1e-12 * kinetic0.max(), rises.max()
    assert energy[0, 0] - energy[-1, 0] > 0.5 * kinetic0[0]  # measured: 5.4 J of 6.4


def test_added_mass_as_a_lagged_force_diverges() -> None:
    """Why the added mass goes into H*: the same arm with the added mass applied as a force
    -H_A ddq_prev - C_A dq (ddq_prev from the last step, as gz-sim and UUV Simulator do) on
    the dry arm blows up within 50 steps: each step multiplies the acceleration error by
    -H_dry^-1 H_A, whose spectral radius is about 10 here."""
    wet_desc = heavy_water_arm()
    dry_desc = replace(wet_desc, links=tuple(replace(link, added_mass=(0.0, 0.0, 0.0),
                                                     added_inertia=(0.0, 0.0, 0.0))
                                             for link in wet_desc.links))
    wet, dry = arm.model_from_description(wet_desc), arm.model_from_description(dry_desc)
    x = HEAVY_X0[0].copy()
    h_a = dynamics.inertia(x[:2], wet) - dynamics.inertia(x[:2], dry)
    radius = np.abs(np.linalg.eigvals(np.linalg.solve(dynamics.inertia(x[:2], dry), h_a)))
    assert radius.max() > 5.0
    still = np.zeros((wet.n_points, 3))
    ddq_prev = np.zeros(2)
    blown_up_at = None
    for k in range(50):
        q, dq = x[:2], x[2:]
        c_a = dynamics.coriolis(q, dq, wet) @ dq - dynamics.coriolis(q, dq, dry) @ dq
        h_a = dynamics.inertia(q, wet) - dynamics.inertia(q, dry)
        x_next = dynamics.step(x, -h_a @ ddq_prev - c_a, still, DT, dry)
        ddq_prev = (x_next[2:] - x[2:]) / DT
        x = x_next
        if not np.all(np.isfinite(x)) or np.abs(x[2:]).max() > 1e3:
            blown_up_at = k
            break
    assert blown_up_at is not None, x  # measured: |dq| > 1e3 rad/s at step 5


# -- 4. strip theory ------------------------------------------------------------------------


@pytest.mark.parametrize("configuration_dependent", [True, False])
def test_one_strip_point_is_the_lumped_model(configuration_dependent: bool) -> None:
    """strip_points=1 puts the one point at length/2: the paper's centroids (to 1e-12)."""
    lumped = arm.model_from_description(
        arm.paper_description("lumped", configuration_dependent))
    strip = arm.model_from_description(
        arm.paper_description("strip", configuration_dependent, strip_points=1))
    rng = np.random.default_rng(12)
    q = rng.uniform(-math.pi, math.pi, (100, 2))
    dq, tau = rng.uniform(-2.0, 2.0, (2, 100, 2))
    u = rng.uniform(-1.0, 1.0, (100, 2, 3))
    x = np.concatenate((q, dq), axis=1)
    for f in (lambda m: dynamics.inertia(q, m), lambda m: dynamics.coriolis(q, dq, m),
              lambda m: dynamics.drag(q, dq, u, m), lambda m: dynamics.hydro_points(q, m),
              lambda m: dynamics.joint_acceleration(q, dq, tau, u, m),
              lambda m: dynamics.step(x, tau, u, DT, m)):
        assert_allclose(f(strip), f(lumped), rtol=0, atol=1e-12)


def _exact_drag(desc: arm.ArmDescription, q: np.ndarray, dq: np.ndarray, u0: np.ndarray,
                grad_u: np.ndarray) -> np.ndarray:
    """D = sum_i int_0^L (b_i / L_i) J(s)^T w(s) |w(s)| ds by adaptive quadrature, the fluid
    u(x) = u0 + grad_u x; b_i times |cos q_j| for a scaled link."""
    model = arm.model_from_description(replace(desc, hydro_model="lumped"))
    fr = dynamics.frames(q, model)
    v = dynamics.link_velocities(fr, dq)
    total = np.zeros(model.dof)
    for i, link in enumerate(desc.links):
        axis = fr.rotation[i][:, 0]
        b = link.drag * (abs(math.cos(q[link.scale_joint - 1])) if link.scale_joint else 1.0)

        def integrand(s: float, i: int = i, axis: np.ndarray = axis, b: float = b,
                      length: float = link.length) -> np.ndarray:
            x = fr.origin[i] + s * axis
            rel = v[i, 3:] + np.cross(v[i, :3], x) - (u0 + grad_u @ x)
            w = rel - (rel @ axis) * axis
            f = (b / length) * np.linalg.norm(w) * w
            wrench = np.concatenate((np.cross(x, f), f))
            return np.where(np.arange(model.dof) <= i, fr.screw @ wrench, 0.0)

        total += quad_vec(integrand, 0.0, link.length, epsabs=1e-14, epsrel=1e-13)[0]
    return total


def _strip_drags(desc: arm.ArmDescription, q: np.ndarray, dq: np.ndarray, u0: np.ndarray,
                 grad_u: np.ndarray, counts: tuple[int, ...] = (5, 10, 20)) -> list:
    out = []
    for points in counts:
        model = arm.model_from_description(replace(desc, hydro_model="strip",
                                                   strip_points=points))
        out.append(dynamics.drag(q, dq, u0 + dynamics.hydro_points(q, model) @ grad_u.T,
                                 model))
    return out


def test_strip_drag_converges_through_a_sign_change() -> None:
    """The paper arm in a planar current that varies in space, at states where the cross-flow
    changes sign along a link (w|w| has a kink: Gauss-Legendre converges algebraically):
    5, 10, 20 points, the error against the exact integral shrinks each time, and 20 points
    are within 1e-3 of the integral. (The differences between successive rules need not
    shrink here: measured errors 1.4e-5, 1.0e-5, 2.7e-6 make D5 - D10 smaller than
    D10 - D20; the smooth case below checks them.)"""
    desc = arm.paper_description()
    probe = arm.model_from_description(replace(desc, hydro_model="strip", strip_points=20))
    rng = np.random.default_rng(13)
    tested = 0
    while tested < 8:
        q, dq = rng.uniform(-math.pi, math.pi, 2), rng.uniform(-2.0, 2.0, 2)
        u0, grad_u = rng.uniform(-0.8, 0.8, 3), rng.uniform(-0.3, 0.3, (3, 3))
        u0[2], grad_u[2], grad_u[:, 2] = 0.0, 0.0, 0.0
        hp = dynamics.hydro(dynamics.frames(q, probe), dq, probe)
        w = dynamics.cross_flow(hp.velocity - (u0 + hp.position @ grad_u.T), hp.link_axis)
        normal_speed = np.einsum("pa,pa->p", w, np.cross([0.0, 0.0, 1.0], hp.link_axis))
        if not np.any(np.ptp(np.sign(normal_speed.reshape(2, 20)), axis=1) > 0):
            continue  # no sign change along either link
        tested += 1
        exact = _exact_drag(desc, q, dq, u0, grad_u)
        values = _strip_drags(desc, q, dq, u0, grad_u)
        errors = [np.abs(value - exact).max() for value in values]
        assert errors[0] > errors[1] > errors[2], errors
        assert errors[2] < 1e-3 * np.abs(exact).max(), errors  # measured: < 3e-4 of it


def test_strip_drag_converges_fast_when_smooth() -> None:
    """A random 3-D arm in a 3-D current varying in space: the cross-flow is smooth along
    each link and Gauss-Legendre converges fast: 2, 5, 10, 20 points, the error against
    the exact integral shrinks until rounding, and is within 1e-12 of it at 20 points
    (measured, relative: 2e-4, 7e-7, 7e-10, 3e-15); D5 - D10 > D10 - D20."""
    desc = random_arm(4, 4)
    rng = np.random.default_rng(24)
    for q, dq in _states(14, desc.dof, count=4, speed=2.0):
        u0, grad_u = rng.uniform(-0.8, 0.8, 3), rng.uniform(-0.3, 0.3, (3, 3))
        exact = _exact_drag(desc, q, dq, u0, grad_u)
        values = _strip_drags(desc, q, dq, u0, grad_u, (2, 5, 10, 20))
        errors = [np.abs(value - exact).max() for value in values]
        scale = np.abs(exact).max()
        for coarse, fine in zip(errors, errors[1:], strict=False):
            assert fine < coarse or fine < 1e-13 * scale, errors
        assert errors[-1] < 1e-12 * scale, errors
        assert np.abs(values[1] - values[2]).max() > np.abs(values[2] - values[3]).max()


def test_strip_equals_lumped_in_uniform_flow() -> None:
    """All points of a link at one relative velocity: strip drag (1, 2, 5, 10 points) equals
    lumped drag at length/2. (a) the arm at rest in a uniform current, random 3-D arm;
    (b) a parallelogram: link 2 of a planar arm translating (dq = (w, -w)) in a current."""
    base = random_arm(15, 4)
    base = replace(base, links=tuple(replace(link, drag_point=(link.length / 2, 0.0, 0.0))
                                     for link in base.links))
    rng = np.random.default_rng(16)
    planar = arm.paper_description(configuration_dependent=False)
    planar = replace(planar, links=(replace(planar.links[0], drag=0.0), planar.links[1]))
    for points in (1, 2, 5, 10):
        for desc, moving in ((base, False), (planar, True)):
            lumped = arm.model_from_description(desc)
            strip = arm.model_from_description(replace(desc, hydro_model="strip",
                                                       strip_points=points))
            for _ in range(5):
                q = rng.uniform(-math.pi, math.pi, desc.dof)
                omega = rng.uniform(-2.0, 2.0)
                dq = np.array([omega, -omega]) if moving else np.zeros(desc.dof)
                current = rng.uniform(-1.0, 1.0, 3)
                if moving:
                    current[2] = 0.0
                d_lumped = dynamics.drag(q, dq, np.tile(current, (lumped.n_points, 1)), lumped)
                d_strip = dynamics.drag(q, dq, np.tile(current, (strip.n_points, 1)), strip)
                assert np.abs(d_lumped).max() > 1e-7
                assert_allclose(d_strip, d_lumped, rtol=0, atol=1e-12)


def _rod_added_inertia(link: arm.Link) -> np.ndarray:
    """The 6x6 added inertia (angular, linear; link axes, about the link origin) of the
    declared translational added mass spread uniformly over [0, L] along x, plus the
    declared added inertia: int (1/L) [[r^T D r, -r^T D], [-D r, D]] ds, r = [s e_x]x."""
    d = np.diag(link.added_mass)
    ex = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])  # [e_x]x
    mean_s, mean_s2 = link.length / 2, link.length**2 / 3
    out = np.zeros((6, 6))
    out[:3, :3] = mean_s2 * ex.T @ d @ ex + np.diag(link.added_inertia)
    out[:3, 3:] = -mean_s * ex.T @ d
    out[3:, :3] = -mean_s * d @ ex
    out[3:, 3:] = d
    return out


def test_strip_added_mass_is_the_uniform_rod() -> None:
    """n >= 2 points: the strip added mass is the analytic uniform rod (any centroid); with
    the centroid at length/2 the arm's H* is the lumped one with added inertia
    + (0, m_az L^2/12, m_ay L^2/12) (the rod's cross inertia about its middle)."""
    desc = random_arm(17, 4)
    for points in (2, 3, 5, 10):
        model = arm.model_from_description(replace(desc, hydro_model="strip",
                                                   strip_points=points))
        for i, link in enumerate(desc.links):
            assert_allclose(model.added_inertia[i], _rod_added_inertia(link), rtol=0,
                            atol=1e-14)
    middle = replace(desc, links=tuple(replace(link, centroid=(link.length / 2, 0.02, -0.01))
                                       for link in desc.links))
    rod_lumped = replace(middle, links=tuple(replace(
        link, centroid=(link.length / 2, 0.0, 0.0),
        added_inertia=(link.added_inertia[0],
                       link.added_inertia[1] + link.added_mass[2] * link.length**2 / 12,
                       link.added_inertia[2] + link.added_mass[1] * link.length**2 / 12))
        for link in middle.links))
    # the lumped added mass sits at the centroid, which must be the rod's middle; the strip
    # arm's centroid is off it (the strips do not depend on it): compare the added parts,
    # H* - H_dry, of both
    strip = arm.model_from_description(replace(middle, hydro_model="strip", strip_points=3))
    lumped = arm.model_from_description(rod_lumped)
    dry = [arm.model_from_description(replace(d, links=tuple(
        replace(link, added_mass=(0.0, 0.0, 0.0), added_inertia=(0.0, 0.0, 0.0))
        for link in d.links))) for d in (middle, rod_lumped)]
    for q, _ in _states(18, 4):
        added_strip = dynamics.inertia(q, strip) - dynamics.inertia(q, dry[0])
        added_lumped = dynamics.inertia(q, lumped) - dynamics.inertia(q, dry[1])
        assert np.abs(added_lumped).max() > 0.01
        assert_allclose(added_strip, added_lumped, rtol=0, atol=1e-12)


def _rho(fr: dynamics.Frames, dq: np.ndarray, model: arm.ArmModel,
         v_f: float) -> np.ndarray:
    """rho_k = sum_p |P_p J_p e_k| b_p (2 |P_p v_p| V_f + V_f^2), P_p the projection normal to
    p's link axis (MODEL.md 5 for n links), from the HydroPoints of the arm."""
    hp = dynamics.hydro(fr, dq, model)
    motion = dynamics.cross_flow(hp.velocity, hp.link_axis)
    g = hp.weight * (2.0 * np.linalg.norm(motion, axis=-1) * v_f + v_f**2)
    rho = np.zeros(model.dof)
    for k, e in enumerate(np.eye(model.dof)):
        column = dynamics.cross_flow(dynamics.hydro(fr, e, model).velocity, hp.link_axis)
        rho[k] = np.sum(np.linalg.norm(column, axis=-1) * g)
    return rho


@pytest.mark.parametrize("name", ["paper", "paper_strip", "random5_strip", "random7"])
def test_drag_split_bounded(name: str) -> None:
    """D(q, dq, u) = D_m(q, dq) + D_wc with D_m = drag(q, dq, 0) and |D_wc,k| <= rho_k, so
    ||D_wc|| <= ||rho|| (eq. 25; V_f = max |u|); the bound is not loose by orders."""
    model = _model(name)
    rng = np.random.default_rng(19)
    ratios = []
    for q, dq in _states(20, model.dof, count=100, speed=2.0):
        u = rng.normal(size=(model.n_points, 3))
        u *= rng.uniform(0.0, 1.5) * rng.uniform(0.2, 1.0, (model.n_points, 1)) \
            / np.linalg.norm(u, axis=-1, keepdims=True)
        v_f = np.linalg.norm(u, axis=-1).max()
        d_wc = dynamics.drag(q, dq, u, model) - dynamics.drag(q, dq, np.zeros_like(u), model)
        rho = _rho(dynamics.frames(q, model), dq, model, v_f)
        assert np.all(np.abs(d_wc) <= rho * (1 + 1e-12) + 1e-15)
        assert np.linalg.norm(d_wc) <= np.linalg.norm(rho) * (1 + 1e-12) + 1e-15
        ratios.append(np.linalg.norm(d_wc) / np.linalg.norm(rho))
    assert max(ratios) > 0.2, max(ratios)


def test_paper_bound_is_model_md() -> None:
    """For the paper arm the n-link rho is MODEL.md 5's: (Lc1 g1 + |L1 c2 + Lc2| g2, Lc2 g2)
    with g_i = b_i (2 |v_i| V_f + V_f^2), v_i the normal speed of centroid i."""
    model, params = _model("paper"), paper_arm.ArmParams()
    for q, dq in _states(21, 2, count=20, speed=2.0):
        v_f = 0.6
        jn = paper_arm.normal_jacobian(q, params)
        b = paper_arm.actual_parameters(q, params)[3:]
        g = b * (2.0 * np.abs(jn @ dq) * v_f + v_f**2)
        expected = np.array([params.Lc1 * g[0] + abs(jn[1, 0]) * g[1], params.Lc2 * g[1]])
        assert_allclose(_rho(dynamics.frames(q, model), dq, model, v_f), expected,
                        rtol=1e-13)


# -- 5. descriptions as data ---------------------------------------------------------------


@pytest.mark.parametrize("desc", [arm.paper_description(), arm.paper_description("strip", False),
                                  random_arm(22, 5, "strip", 7), vertical_arm(23, 3)],
                         ids=["paper", "paper_strip", "random5", "vertical3"])
def test_description_round_trips(desc: arm.ArmDescription) -> None:
    """description_from_dict(description_to_dict(d)) == d, also through YAML."""
    data = arm.description_to_dict(desc)
    # Exact: the floats are copied through, and YAML writes each as its repr, which
    # reads back to the same double.
    assert arm.description_from_dict(data) == desc
    assert arm.description_from_dict(yaml.safe_load(yaml.safe_dump(data))) == desc
    assert arm.description_to_dict(arm.description_from_dict(data)) == data


def _paper_dict() -> dict:
    return copy.deepcopy(arm.description_to_dict(arm.paper_description()))


@pytest.mark.parametrize(("edit", "words"), [
    (lambda d: d["links"][1].update(mass=-1.0), ["mass", "links[1]", "link2"]),
    (lambda d: d["links"][1].update(mass="5"), ["mass", "links[1]"]),
    (lambda d: d["links"][0].update(length=0.0), ["length", "links[0]", "link1"]),
    (lambda d: d["links"][1].update(axis=[0.0, 0.5, 0.5]), ["axis", "unit", "links[1]"]),
    (lambda d: d["links"][1].update(colour="red"), ["colour", "links[1]"]),
    (lambda d: d.update(colour="red"), ["colour", "arm"]),
    (lambda d: d["links"][1].update(centroid=[0.1, 0.0]), ["centroid", "3", "links[1]"]),
    (lambda d: d["links"][0].update(inertia=[0.1, 0.1, 0.1, 0.0]), ["inertia", "links[0]"]),
    (lambda d: d["links"][0].update(inertia=[1, 1, 1, 2, 0, 0]), ["inertia", "links[0]"]),
    (lambda d: d["links"][1].update(centroid=[0.1, "a", 0.0]), ["centroid", "links[1]"]),
    (lambda d: d["links"][1].update(centroid=[0.1, None, 0.0]), ["centroid", "links[1]"]),
    (lambda d: d["links"][1].update(centroid=[0.1, True, 0.0]), ["centroid", "links[1]"]),
    (lambda d: d["links"][1].update(origin=[0.1, [0.0], 0.0]), ["origin", "links[1]"]),
    (lambda d: d["links"][1].update(origin=None), ["origin", "links[1]"]),
    (lambda d: d["links"][1].update(centroid=0.2), ["centroid", "links[1]"]),
    (lambda d: d["links"][1].update(origin=[math.inf, 0.0, 0.0]), ["origin", "links[1]"]),
    (lambda d: d["links"][1].update(added_mass=[1.0, -1.0, 1.0]), ["added", "links[1]"]),
    (lambda d: d["links"][1].update(name=5), ["name", "links[1]"]),
    (lambda d: d["links"][1].update(scale_joint=3), ["scale_joint", "link 2", "link2"]),
    (lambda d: d["links"][1].update(scale_joint=-1), ["scale_joint", "link 2"]),
    (lambda d: d["links"][1].update(scale_joint=1.0), ["scale_joint", "links[1]"]),
    (lambda d: d.update(hydro_model="strips"), ["hydro_model", "strips"]),
    (lambda d: d.update(strip_points=0), ["strip_points"]),
    (lambda d: d.update(strip_points=5.0), ["strip_points"]),
    (lambda d: d.update(base=[0.0, 0.0]), ["base"]),
    (lambda d: d.update(gravity=None), ["gravity"]),
    (lambda d: d.update(fluid_density=-1.0), ["fluid_density"]),
    (lambda d: d.pop("links"), ["links"]),
    (lambda d: d["links"].__setitem__(1, 5), ["links[1]"]),
], ids=lambda v: "" if callable(v) else "-".join(v))
def test_bad_descriptions_name_the_field_and_link(edit, words: list[str]) -> None:
    data = _paper_dict()
    edit(data)
    with pytest.raises(ValueError) as err:
        arm.description_from_dict(data)
    for word in words:
        assert word in str(err.value), (word, str(err.value))
