"""The n-link arm's linear-in-parameters structure (eq. 22): regressor and base parameters.

Pure numpy (and scipy for the QR). The Slotine-Li regressor Y(q, dq, u_r', u_r'') is
derived from the arm description by a modified Newton-Euler pass, never typed:
Y theta = H u_r'' + C u_r' + G + F + D_m, linear in

- per link, the 21 entries of its 6x6 inertia about its origin in its own axes
  (rigid body plus added mass, eq. 5), and its net weight (m - rho V) and net first
  moment (m c - rho V c_b) (eq. 4);
- per link, its drag coefficient b (D_m: drag from the measured motion, eq. 25);
- per joint with declared friction, its Coulomb and viscous coefficients (eq. 8).

The inertial and weight columns are reduced to base parameters by a QR of
the regressor stacked over random states (the columns that the motion cannot tell
apart from earlier ones are folded into those); the drag and friction columns are kept.

For link i with body-frame velocity v, reference velocity w = J u_r' and reference
acceleration a = J u_r'' + dJ u_r', the inertia columns are J_i^T [E a + B(E, v) w]
over the basis E of symmetric 6x6 matrices, with the B of uw_arm_sim.model.dynamics: the
Christoffel-consistent C, so dH/dt - 2C is skew and (19)-(24) hold.

The plant uses it to publish the true values of what the law estimates
(:func:`parameters`); the law (``uw_arm_controller.nlink``) to adapt them.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike, NDArray

from uw_arm_sim.model import dynamics as dyn
from uw_arm_sim.model import kernels
from uw_arm_sim.model.arm import ArmModel, cross3

Array = NDArray[np.float64]

UPPER = [(r, c) for r in range(6) for c in range(r, 6)]
_INERTIA_NAMES = [f"M{r}{c}" for r, c in UPPER]
_WEIGHT_NAMES = ["w", "wcx", "wcy", "wcz"]


def _basis() -> Array:
    """The 21 symmetric 6x6 basis matrices E_p, (21, 6, 6)."""
    out = np.zeros((21, 6, 6))
    for p, (r, c) in enumerate(UPPER):
        out[p, r, c] = out[p, c, r] = 1.0
    return out


_BASIS = _basis()


@dataclass(frozen=True)
class Structure:
    """How the regressor's full columns map to the estimated parameters.

    theta = P theta_full, and Y_full = Y P (exactly, for the model's structure).
    """

    names: tuple[str, ...]  #: the estimated parameters, in order
    columns: Array  #: indices of the full columns that the estimated ones are
    fold: Array  #: P, (n_params, n_full)
    n_base: int  #: the first n_base are base inertial parameters, then drag, friction
    n_drag: int
    friction_joints: tuple[int, ...]  #: 0-based joints whose friction is estimated


def full_names(model: ArmModel) -> list[str]:
    """Names of the full parameter vector's entries: ``<link>.<entry>`` and
    ``<joint>.<fc|fv>``, the links by their URDF names for an arm read from a URDF
    (link1..linkn for an arm file, as its tables always had), the joints by their names."""
    desc = model.description
    links = [link.name for link in desc.links] if desc.source_urdf else \
        [f"link{i + 1}" for i in range(model.dof)]
    names = [f"{link}.{n}" for link in links for n in _INERTIA_NAMES + _WEIGHT_NAMES]
    names += [f"{link}.b" for link in links]
    joints = desc.joint_names
    names += [f"{joints[j]}.{n}" for j in _friction_joints(model) for n in ("fc", "fv")]
    return names


def _friction_joints(model: ArmModel) -> tuple[int, ...]:
    return tuple(int(j) for j in np.flatnonzero((model.coulomb > 0.0) | (model.viscous > 0.0)))


def full_regressor(q: ArrayLike, dq: ArrayLike, du_r: ArrayLike, ddu_r: ArrayLike,
                   model: ArmModel) -> Array:
    """Y_full with Y_full theta_full = H u_r'' + C u_r' + G + F + D_m, (..., n, n_full).

    Compiled (:func:`uw_arm_sim.model.kernels.full_regressor`): the equations of
    :func:`reference_full_regressor`, one state at a time.
    """
    parts = [np.asarray(a, dtype=np.float64) for a in (q, dq, du_r, ddu_r)]
    n = model.dof
    batch = np.broadcast_shapes(*(a.shape[:-1] for a in parts))
    flat = [kernels.arg(np.broadcast_to(a, batch + (n,))).reshape(-1, n)
            for a in parts]
    out = np.empty(batch + (n, 26 * n + 2 * len(_friction_joints(model))))
    kernels.full_regressor(*flat, kernels.packed(model), out.reshape((-1,) + out.shape[-2:]))
    return out


def reference_full_regressor(q: ArrayLike, dq: ArrayLike, du_r: ArrayLike, ddu_r: ArrayLike,
                             model: ArmModel) -> Array:
    """Y_full in numpy: the reference that :func:`full_regressor` compiles."""
    q, dq = np.asarray(q, dtype=np.float64), np.asarray(dq, dtype=np.float64)
    du_r, ddu_r = np.asarray(du_r, dtype=np.float64), np.asarray(ddu_r, dtype=np.float64)
    fr = dyn.frames(q, model)
    n = model.dof
    s = fr.screw
    v = dyn.link_velocities(fr, dq)
    w = np.cumsum(s * du_r[..., None], axis=-2)
    a = np.cumsum(s * ddu_r[..., None] + dyn.cross_motion(v, s) * du_r[..., None], axis=-2)
    x_inv = dyn.motion_to_body(fr.rotation, fr.origin)
    v_b, w_b, a_b = (np.einsum("...iab,...ib->...ia", x_inv, z) for z in (v, w, a))
    # screws in each link's axes: J_i^T f_world = (X^-1 S_k) . f_body for k <= i
    s_b = np.einsum("...iab,...kb->...ika", x_inv, s)  # (..., i, k, 6)
    lower = np.tril(np.ones((n, n)))  # [i, k]: joint k moves link i
    columns = []
    # inertia: f_body = E a + B(E, v) w, for each basis E (the modified Newton-Euler pass)
    e = _BASIS
    vb, wb, ab = v_b[..., None, :], w_b[..., None, :], a_b[..., None, :]
    f_in = (np.einsum("pab,...ipb->...ipa", e, np.broadcast_to(ab, ab.shape[:-2] + (21, 6)))
            + 0.5 * (dyn.cross_force(vb, np.einsum("pab,...ib->...ipa", e, w_b))
                     - np.einsum("pab,...ib->...ipa", e, dyn.cross_motion(v_b, w_b))
                     + dyn.cross_force(wb, np.einsum("pab,...ib->...ipa", e, v_b))))
    y_in = np.einsum("...ika,...ipa,ik->...kip", s_b, f_in, lower)  # (..., k, i, 21)
    # weight: G = -J^T wrench, wrench = (h x g, w g), h = w p + R (w c)
    g = model.gravity
    wrench_w = np.concatenate((cross3(fr.origin, g), np.broadcast_to(g, fr.origin.shape)),
                              axis=-1)  # per unit net weight, (..., i, 6)
    rot_cols = np.swapaxes(fr.rotation, -1, -2)  # R e_c as rows, (..., i, c, 3)
    wrench_c = np.concatenate((cross3(rot_cols, g), np.zeros_like(rot_cols)), axis=-1)
    wrench = np.concatenate((wrench_w[..., None, :], wrench_c), axis=-2)  # (..., i, 4, 6)
    y_wt = -np.einsum("...ka,...ipa,ik->...kip", s, wrench, lower)
    per_link = np.concatenate((y_in, y_wt), axis=-1)  # (..., k, i, 25)
    columns.append(per_link.reshape(per_link.shape[:-2] + (n * 25,)))
    # drag from the measured motion, per unit b of each link (the constant-parameter model)
    hp = dyn.hydro(fr, dq, model, per_unit_b=True)
    flow = dyn.cross_flow(hp.velocity, hp.link_axis)
    speed = np.sqrt(np.einsum("...a,...a->...", flow, flow))
    force = (hp.weight * speed)[..., None] * flow
    drag_cols = []
    for i in range(n):
        on = (model.link_of_point == i)[:, None]
        drag_cols.append(dyn.point_forces_to_torques(fr, model, hp.position, force * on))
    columns.append(np.stack(drag_cols, axis=-1))
    fric = []
    for j in _friction_joints(model):
        unit = np.zeros(n)
        unit[j] = 1.0
        fric.append(unit * np.tanh(dq[..., j:j + 1] / model.coulomb_velocity))
        fric.append(unit * dq[..., j:j + 1])
    if fric:
        columns.append(np.stack(fric, axis=-1))
    return np.concatenate(columns, axis=-1)


def full_parameters(q: ArrayLike, model: ArmModel, dry: bool = False) -> Array:
    """theta_full: the true values at q (added mass and drag scaled where declared), or
    with ``dry`` the nominal dry model (no added mass, buoyancy, drag or friction)."""
    q = np.asarray(q, dtype=np.float64)
    batch = q.shape[:-1]
    n = model.dof
    scale = np.ones(batch + (n,))
    for i, j in enumerate(model.scale_joint):
        if j >= 0:
            scale[..., i] = np.cos(q[..., j])
    m_body = model.rigid_inertia + (0.0 if dry else scale[..., None, None]
                                    * model.added_inertia)
    m_body = np.broadcast_to(m_body, batch + (n, 6, 6))
    rows, cols = zip(*UPPER, strict=True)
    inertia = m_body[..., list(rows), list(cols)]  # (..., n, 21)
    weight = np.concatenate((model.mass[:, None], model.mass[:, None] * model.centroid),
                            axis=1) if dry else model.weight
    per_link = np.concatenate((inertia, np.broadcast_to(weight, batch + weight.shape)), axis=-1)
    b = np.array([link.drag for link in model.description.links])
    b = np.zeros(batch + (n,)) if dry else b * np.where(model.scale_joint >= 0,
                                                        np.abs(scale), 1.0)
    fric = [x for j in _friction_joints(model) for x in (model.coulomb[j], model.viscous[j])]
    fric_arr = np.zeros(batch + (len(fric),)) if dry else np.broadcast_to(
        np.array(fric), batch + (len(fric),))
    return np.concatenate((per_link.reshape(batch + (n * 25,)), b, fric_arr), axis=-1)


def structure(model: ArmModel, samples: int = 40, seed: int = 0,
              rtol: float = 1e-9) -> Structure:
    """The base parameters: a QR of Y_full stacked over seeded random states."""
    n = model.dof
    rng = np.random.default_rng(seed)
    q, dq, du, ddu = (rng.uniform(-np.pi, np.pi, (samples, n)) for _ in range(4))
    y = full_regressor(q, dq, du, ddu, model).reshape(samples * n, -1)
    n_full = y.shape[1]
    n_inertial = 25 * n
    y_in = y[:, :n_inertial]
    norms = np.linalg.norm(y_in, axis=0)
    live = np.flatnonzero(norms > rtol * max(norms.max(), 1e-300))
    # Unpivoted QR: |R_jj| is how much of column j lies outside the span of the columns
    # before it, so the base parameters are the first independent columns in description
    # order, whatever the samples.
    y_n = y_in[:, live] / norms[live]
    diag = np.abs(np.diag(np.linalg.qr(y_n, mode="r")))
    keep = diag > rtol ** 0.5 * diag.max()
    independent, dependent = live[keep], live[~keep]
    # Y_dep = Y_ind beta: the dependent columns fold into the independent ones
    beta = scipy.linalg.lstsq(y_in[:, independent], y_in[:, dependent])[0] if len(dependent) \
        else np.zeros((len(independent), 0))
    rank = len(independent)
    n_rest = n_full - n_inertial
    fold = np.zeros((rank + n_rest, n_full))
    fold[np.arange(rank), independent] = 1.0
    fold[:rank, dependent] += beta
    fold[rank + np.arange(n_rest), n_inertial + np.arange(n_rest)] = 1.0
    names_full = full_names(model)
    columns = np.concatenate((independent, n_inertial + np.arange(n_rest)))
    return Structure(names=tuple(names_full[c] for c in columns), columns=columns, fold=fold,
                     n_base=rank, n_drag=n, friction_joints=_friction_joints(model))


def regressor(q: ArrayLike, dq: ArrayLike, du_r: ArrayLike, ddu_r: ArrayLike,
              model: ArmModel, st: Structure) -> Array:
    """Y(q, dq, u_r', u_r'') on the estimated parameters (eq. 22), (..., n, n_params)."""
    return full_regressor(q, dq, du_r, ddu_r, model)[..., st.columns]


def reference_regressor(q: ArrayLike, dq: ArrayLike, du_r: ArrayLike, ddu_r: ArrayLike,
                        model: ArmModel, st: Structure) -> Array:
    """Y in numpy (:func:`reference_full_regressor`): the reference of :func:`regressor`."""
    return reference_full_regressor(q, dq, du_r, ddu_r, model)[..., st.columns]


def parameters(q: ArrayLike, model: ArmModel, st: Structure, dry: bool = False) -> Array:
    """theta = P theta_full: the true estimated-parameter values at q (or the dry ones)."""
    return np.einsum("pf,...f->...p", st.fold, full_parameters(q, model, dry=dry))
