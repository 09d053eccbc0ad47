"""Invariants of the ocean model (MODEL.md section 3; paper eq. 9)."""
from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from uw_ocean_env import ocean

PAPER = ocean.OceanParams()


def _random_points(rng: np.random.Generator, n: int, p: ocean.OceanParams) -> np.ndarray:
    """n points in the water column, between the seabed and the free surface."""
    xy = rng.uniform(-20.0, 20.0, (n, 2))
    z = rng.uniform(-p.depth, 0.0, (n, 1))
    return np.concatenate((xy, z), axis=-1)


def test_paper_phase_speed_and_seabed_amplitude() -> None:
    """v_w = 3.949 m/s (deep rule, g = 9.8) and u_wa = 0.1074 m/s, to the printed digits."""
    assert_allclose(ocean.phase_speed(PAPER), 3.949, rtol=0, atol=5e-4)
    assert_allclose(ocean.wave_speed_amplitude(PAPER, -PAPER.depth), 0.1074, rtol=0, atol=5e-5)
    # The closed form of MODEL.md 3: u_wa = xi_a omega / sinh(k h).
    k = 2.0 * math.pi / 10.0
    omega = math.sqrt(9.8 * 10.0 / (2.0 * math.pi)) * k
    assert_allclose(ocean.angular_frequency(PAPER), omega, rtol=1e-14)
    assert_allclose(ocean.wave_speed_amplitude(PAPER, -5.0), 0.5 * omega / math.sinh(k * 5.0),
                    rtol=1e-14)
    # V_f = |u_c| + u_wa for the robust term.
    assert_allclose(ocean.fluid_speed_bound(PAPER, -5.0), 0.5 + 0.1074, rtol=0, atol=5e-5)


def test_vertical_velocity_vanishes_on_seabed() -> None:
    """w = xi_a omega sinh(0)/sinh(kh) sin(.) = 0 on z = -h, at any x, y, t (sinh, not cosh)."""
    rng = np.random.default_rng(0)
    pts = _random_points(rng, 50, PAPER)
    pts[:, 2] = -PAPER.depth
    t = rng.uniform(0.0, 10.0)
    w = ocean.wave_velocity(pts, t, PAPER)[:, 2]
    # With cosh the seabed value would be up to u_wa = 0.107 m/s; sinh(0) is exactly 0.
    assert_allclose(w, 0.0, rtol=0, atol=1e-15)


def test_seabed_horizontal_speed_peaks_at_wave_speed_amplitude() -> None:
    """On the seabed max_t |u| = wave_speed_amplitude(-h); the peak is at phase 0 (x = t = 0)."""
    n = 20001
    period = 2.0 * math.pi / ocean.angular_frequency(PAPER)
    t = np.linspace(0.0, period, n)
    pts = np.broadcast_to(np.array([[0.0, 0.0, -PAPER.depth]]), (n, 1, 3))
    u = ocean.wave_velocity(pts, t, PAPER)[:, 0, :]
    uwa = ocean.wave_speed_amplitude(PAPER, -PAPER.depth)
    # t = 0 and t = period hit phase 0 exactly: |u| = u_wa there, to roundoff.
    assert_allclose(np.max(np.hypot(u[:, 0], u[:, 1])), uwa, rtol=1e-12)
    assert_allclose(u[0], (uwa, 0.0, 0.0), rtol=0, atol=1e-15)


@pytest.mark.parametrize("z", [-5.0, -3.7, -1.2, 0.0])
def test_amplitudes_through_the_depth(z: float) -> None:
    """u at phase 0 is xi_a w cosh(k(z+h))/sinh(kh); w at phase pi/2 is xi_a w sinh(.)/sinh(kh)."""
    k, omega = ocean.wave_number(PAPER), ocean.angular_frequency(PAPER)
    a = PAPER.wave_amplitude
    u = ocean.wave_velocity(np.array([[0.0, 0.0, z]]), 0.0, PAPER)[0]
    # phase k x - omega t = pi/2 at x = L_w / 4, t = 0: u = 0 and w is at its peak.
    w = ocean.wave_velocity(np.array([[PAPER.wave_length / 4.0, 0.0, z]]), 0.0, PAPER)[0]
    h = PAPER.depth
    assert_allclose(u[0], a * omega * math.cosh(k * (z + h)) / math.sinh(k * h), rtol=1e-13)
    assert_allclose(w[2], a * omega * math.sinh(k * (z + h)) / math.sinh(k * h),
                    rtol=1e-13, atol=1e-15)
    assert_allclose(ocean.wave_speed_amplitude(PAPER, z), u[0], rtol=1e-13)


def test_vertical_amplitude_at_surface_is_xi_omega() -> None:
    """At z = 0, sinh(kh)/sinh(kh) = 1: the vertical amplitude is xi_a omega."""
    omega = ocean.angular_frequency(PAPER)
    w = ocean.wave_velocity(np.array([[PAPER.wave_length / 4.0, 0.0, 0.0]]), 0.0, PAPER)[0, 2]
    # cosh(kh)/sinh(kh) = coth(pi) = 1.0037 would miss by 4.6e-3 m/s.
    assert_allclose(w, PAPER.wave_amplitude * omega, rtol=1e-13)


def _velocity_gradient(p: ocean.OceanParams, pts: np.ndarray, t: float) -> np.ndarray:
    """du_i/dx_j by central differences, (P, 3, 3)."""
    h = 1e-5
    grad = np.empty(pts.shape[:-1] + (3, 3))
    for j in range(3):
        dx = np.zeros(3)
        dx[j] = h
        plus = ocean.wave_velocity(pts + dx, t, p)
        minus = ocean.wave_velocity(pts - dx, t, p)
        grad[..., :, j] = (plus - minus) / (2.0 * h)
    return grad


@pytest.mark.parametrize("heading", [0.0, 0.7, -2.3])
def test_wave_field_is_divergence_free_and_irrotational(heading: float) -> None:
    """Airy waves: div u = 0 and curl u = 0 everywhere in the water column."""
    p = ocean.OceanParams(wave_heading=heading)
    rng = np.random.default_rng(1)
    pts = _random_points(rng, 40, p)
    t = float(rng.uniform(0.0, 10.0))
    grad = _velocity_gradient(p, pts, t)
    # Gradient terms reach k xi_a omega coth(kh) = 0.78 1/s; measured |div|, |curl| <= 8.3e-11
    # (central differences, h = 1e-5). cosh in w would leave a divergence of
    # k xi_a omega e^{-k(z+h)} / sinh(kh), 0.067 1/s on the seabed.
    scale = ocean.wave_number(p) * ocean.wave_speed_amplitude(p, 0.0)
    assert np.max(np.abs(grad)) > 0.1 * scale  # the field is not trivially zero
    div = np.trace(grad, axis1=-2, axis2=-1)
    curl = np.stack((grad[:, 2, 1] - grad[:, 1, 2],
                     grad[:, 0, 2] - grad[:, 2, 0],
                     grad[:, 1, 0] - grad[:, 0, 1]), -1)
    assert_allclose(div, 0.0, rtol=0, atol=1e-8)
    assert_allclose(curl, 0.0, rtol=0, atol=1e-8)


@pytest.mark.parametrize(("depth", "wave_length"), [(5.0, 10.0), (0.3, 10.0), (40.0, 7.0)])
def test_exact_dispersion_relation(depth: float, wave_length: float) -> None:
    """dispersion='exact': omega^2 = g k tanh(k h)."""
    # A low wave: the phase speed does not depend on it, and it does not break.
    p = ocean.OceanParams(depth=depth, wave_length=wave_length, dispersion="exact",
                          wave_amplitude=0.1)
    k, omega = ocean.wave_number(p), ocean.angular_frequency(p)
    assert_allclose(omega**2, p.g * k * math.tanh(k * depth), rtol=1e-13)


def test_paper_rule_is_the_default_and_differs_from_exact() -> None:
    """The default is the paper's deep rule (3.9493 m/s), not the exact 3.9419 m/s."""
    exact = ocean.phase_speed(ocean.OceanParams(dispersion="exact"))
    assert PAPER.dispersion == "paper"
    assert_allclose(ocean.phase_speed(PAPER), math.sqrt(9.8 * 10.0 / (2.0 * math.pi)), rtol=1e-14)
    # tanh(pi) = 0.99627: the two differ by 7.4e-3 m/s, far above the 1e-12 tolerance.
    assert abs(ocean.phase_speed(PAPER) - exact) > 5e-3


def test_shallow_rule_below_one_twentieth_of_the_wave_length() -> None:
    """h < L_w/20: v_w = sqrt(g h); h >= L_w/20: the deep rule sqrt(g L_w / 2 pi)."""
    shallow = ocean.OceanParams(depth=0.49, wave_length=10.0, wave_amplitude=0.1)
    assert_allclose(ocean.phase_speed(shallow), math.sqrt(9.8 * 0.49), rtol=1e-14)
    edge = ocean.OceanParams(depth=0.5, wave_length=10.0, wave_amplitude=0.1)
    assert_allclose(ocean.phase_speed(edge), math.sqrt(9.8 * 10.0 / (2.0 * math.pi)), rtol=1e-14)


def test_heading_rotates_the_horizontal_velocity() -> None:
    """v(R p; heading) = R v(p; 0) in the horizontal, and w is unchanged."""
    rng = np.random.default_rng(2)
    heading = float(rng.uniform(-math.pi, math.pi))
    c, s = math.cos(heading), math.sin(heading)
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    pts = _random_points(rng, 30, PAPER)
    t = float(rng.uniform(0.0, 10.0))
    v0 = ocean.wave_velocity(pts, t, PAPER)
    v1 = ocean.wave_velocity(pts @ rot.T, t, ocean.OceanParams(wave_heading=heading))
    # Velocities are <= 0.4 m/s; a heading ignored or applied backwards errs by O(0.1).
    assert_allclose(v1, v0 @ rot.T, rtol=0, atol=1e-12)


def test_batch_shapes_broadcast() -> None:
    """points (B, P, 3) with t (B,) give (B, P, 3), row b equal to a single call at t[b]."""
    rng = np.random.default_rng(3)
    b, n = 4, 5
    pts = _random_points(rng, b * n, PAPER).reshape(b, n, 3)
    t = rng.uniform(0.0, 10.0, b)
    wave = ocean.wave_velocity(pts, t, PAPER)
    current = ocean.current_velocity(pts, t, PAPER)
    assert wave.shape == (b, n, 3)
    assert current.shape == (b, n, 3)
    for i in range(b):
        assert_allclose(wave[i], ocean.wave_velocity(pts[i], t[i], PAPER), rtol=0, atol=1e-15)
    assert_allclose(current, np.broadcast_to(PAPER.current, (b, n, 3)), rtol=0, atol=0)


def test_still_water_has_no_waves() -> None:
    """wave_amplitude = 0 is allowed and gives a zero wave field."""
    p = ocean.OceanParams(wave_amplitude=0.0, current=(0.0, 0.0, 0.0))
    pts = _random_points(np.random.default_rng(4), 10, p)
    assert_allclose(ocean.wave_velocity(pts, 1.3, p), 0.0, rtol=0, atol=0)
    assert_allclose(ocean.current_velocity(pts, 1.3, p), 0.0, rtol=0, atol=0)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"depth": -5.0},
        {"depth": 0.0},
        {"wave_length": 0.0},
        {"wave_length": -10.0},
        {"wave_amplitude": -0.5},
        {"wave_amplitude": math.nan},
        {"g": 0.0},
        {"dispersion": "deep"},
        {"current": (0.5, 0.0)},
        {"current": (math.inf, 0.0, 0.0)},
        {"wave_heading": math.nan},
    ],
)
def test_invalid_parameters_raise(kwargs: dict[str, object]) -> None:
    """Non-physical ocean parameters are refused at construction."""
    with pytest.raises(ValueError):
        ocean.OceanParams(**kwargs)  # type: ignore[arg-type]


@pytest.mark.parametrize(("amplitude", "length", "depth"), [(0.75, 10.0, 5.0), (0.5, 10.0, 1.2)])
def test_breaking_waves_are_refused(amplitude: float, length: float, depth: float) -> None:
    """Height 2 xi_a beyond L_w/7 (steepness) or 0.78 h (depth) is no linear wave."""
    with pytest.raises(ValueError, match="breaks"):
        ocean.check_unbroken(ocean.OceanParams(wave_amplitude=amplitude, wave_length=length,
                                               depth=depth))
    ocean.check_unbroken(ocean.OceanParams())  # the paper's wave: 1 m high, 10 m long, 5 m deep
