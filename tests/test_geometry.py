"""The conventions of docs/conventions.md, pinned down."""
import numpy as np
import pytest
import scipy.linalg as sl

from medvs.geometry import (T_from_pose, exp_twist, integrate, inverse, log_transform, pose_from_T,
                            rotation_from_rpy, rotation_from_thetau, skew, thetau_from_rotation,
                            twist_transform)

rng = np.random.default_rng(3)


def hat(xi):
    M = np.zeros((4, 4))
    M[:3, :3] = skew(xi[3:])
    M[:3, 3] = xi[:3]
    return M


@pytest.mark.parametrize("k", range(5))
def test_exp_twist_is_the_matrix_exponential(k):
    xi = rng.normal(size=6) * [0.1, 0.1, 0.1, 0.5, 0.5, 0.5]  # |ω| < π: log is unique
    np.testing.assert_allclose(exp_twist(xi, 0.3), sl.expm(0.3 * hat(xi)), atol=1e-12)
    np.testing.assert_allclose(log_transform(exp_twist(xi, 1.0)), xi, atol=1e-10)


@pytest.mark.parametrize("theta", [1e-10, 0.3, 2.0, np.pi - 1e-6, np.pi])
def test_thetau_round_trip(theta):
    u = np.array([1.0, -2.0, 0.5]) / np.linalg.norm([1.0, -2.0, 0.5])
    R = rotation_from_thetau(theta * u)
    tu = thetau_from_rotation(R)
    np.testing.assert_allclose(rotation_from_thetau(tu), R, atol=1e-9)
    assert abs(np.linalg.norm(tu) - theta) < 1e-9


def test_rotation_is_counter_clockwise_about_the_axis():
    np.testing.assert_allclose(rotation_from_thetau([0, 0, np.pi / 2]) @ [1, 0, 0], [0, 1, 0], atol=1e-15)
    np.testing.assert_allclose(rotation_from_rpy([0, 0, np.pi / 2]), rotation_from_thetau([0, 0, np.pi / 2]))


@pytest.mark.parametrize("rpy", [(0.3, -1.1, 2.5), (np.pi, 0, 0), (2.9, 0.26, 0.7), (-3.0, 1.5, -0.2)])
def test_rpy_matches_scipy(rpy):
    """Roll, pitch, yaw about the fixed x, y, z axes: scipy's intrinsic z-y'-x'' with the angles yaw, pitch, roll."""
    from scipy.spatial.transform import Rotation

    ref = Rotation.from_euler("ZYX", rpy[::-1]).as_matrix()
    np.testing.assert_allclose(rotation_from_rpy(rpy), ref, rtol=0, atol=1e-15)


# Around 0, the switch of thetau_from_rotation to the symmetric part at π − 1e-4, and π.
ANGLES = [0.0, 1e-9, 1e-8, 0.3, 2.0, 3.0, np.pi - 1e-3, np.pi - 1e-4, np.pi - 1e-6, np.pi]


@pytest.mark.parametrize("theta", ANGLES)
def test_thetau_conversions_match_scipy(theta):
    """The θu conversions are hand-written for speed (see their comments): scipy's Rotation is the reference."""
    from scipy.spatial.transform import Rotation

    for u in np.random.default_rng(7).normal(size=(6, 3)):
        tu = theta * u / np.linalg.norm(u)
        R = rotation_from_thetau(tu)
        np.testing.assert_allclose(R, Rotation.from_rotvec(tu).as_matrix(), rtol=0, atol=1e-15)
        mine, ref = thetau_from_rotation(R), Rotation.from_matrix(R).as_rotvec()
        if theta == np.pi and mine @ ref < 0:
            ref = -ref  # at π, θu and −θu are the same rotation
        # θu = θ w / (2 sin θ) carries ε θ / sin θ ≤ 2.2e-16 π / sin(1e-4) ≈ 7e-12 below the switch.
        np.testing.assert_allclose(mine, ref, rtol=0, atol=1e-11)


def test_static_point_moves_as_minus_v_minus_omega_cross_X():
    """Camera twist (v, ω) in the camera frame: a static point obeys Ẋ = −v − ω × X."""
    X = np.array([0.05, -0.02, 0.4])
    v = np.array([0.01, -0.03, 0.02, 0.2, -0.1, 0.3])
    h = 1e-6
    # The camera moves by exp(v h); the point seen from the new camera is c'Tc X.
    Xp = (inverse(exp_twist(v, h)) @ np.append(X, 1))[:3]
    Xm = (inverse(exp_twist(v, -h)) @ np.append(X, 1))[:3]
    np.testing.assert_allclose((Xp - Xm) / (2 * h), -v[:3] - np.cross(v[3:], X), atol=1e-8)


def test_twist_transform_maps_a_frame_twist_to_another_frame():
    """aVb v_b is the same rigid motion as v_b, seen from frame a: aTb exp(v_b) bTa = exp(aVb v_b)."""
    aTb = T_from_pose([0.1, -0.2, 0.05], [0.3, 0.2, -0.4])
    vb = np.array([0.02, 0.01, -0.03, 0.1, 0.2, -0.3])
    lhs = aTb @ exp_twist(vb, 0.5) @ inverse(aTb)
    np.testing.assert_allclose(lhs, exp_twist(twist_transform(aTb) @ vb, 0.5), atol=1e-12)


def test_integrate_moves_in_the_current_frame():
    T = T_from_pose([0, 0, 0], [0, 0, np.pi / 2])
    # +x of the rotated frame is world +y.
    np.testing.assert_allclose(integrate(T, [0.1, 0, 0, 0, 0, 0], 1.0)[:3, 3], [0, 0.1, 0], atol=1e-15)


def test_pose_vector_round_trip():
    p = np.array([0.1, 0.2, 0.3, 0.4, -0.5, 0.6])
    np.testing.assert_allclose(pose_from_T(T_from_pose(p[:3], p[3:])), p, atol=1e-12)
    np.testing.assert_allclose(inverse(T_from_pose(p[:3], p[3:])) @ T_from_pose(p[:3], p[3:]), np.eye(4),
                               atol=1e-15)


# -- polygon coverage of a pixel grid ------------------------------------------------------------

def _star(n=300, c=(0.37, 6.2)):
    th = np.linspace(0, 2 * np.pi, n, endpoint=False)
    r = 3.3 + 0.8 * np.cos(3 * th)
    return np.column_stack([r * np.cos(th) + c[0], r * np.sin(th) + c[1]])


def test_polygon_coverage_is_the_covered_area():
    """Summed, the fractions are the area (a hole subtracts); pixel by pixel they match a
    64 × 64 supersampling, whose own error is at most the boundary's share of a sub-pixel row
    and column, 2/64 of a pixel."""
    from matplotlib.path import Path

    from medvs.sections.coverage import polygon_coverage
    from medvs.geometry.polygon import polygon_moments

    star = _star()
    hole = 0.7 * np.column_stack([np.cos(np.linspace(0, -2 * np.pi, 100, endpoint=False)),
                                  np.sin(np.linspace(0, -2 * np.pi, 100, endpoint=False))]) + [0.3, 6.0]
    cov = polygon_coverage([star, hole], (14, 14), 1.0, 7.0)
    area = polygon_moments(star, 0)[0, 0] - polygon_moments(hole[::-1], 0)[0, 0]
    assert abs(cov.sum() - area) < 1e-12 * area
    n = 64
    g = (np.arange(14 * n) + 0.5) / n - 0.5                     # sub-pixel centres, grid units
    X, Y = np.meshgrid(g - 7.0, g)
    pts = np.column_stack([X.ravel(), Y.ravel()])
    inside = Path(star).contains_points(pts) & ~Path(hole).contains_points(pts)
    ref = inside.reshape(14, n, 14, n).mean(axis=(1, 3))
    assert np.abs(cov - ref).max() < 2 / n


@pytest.mark.parametrize("shift", [-5.0, 5.0, 30.0])
def test_polygon_coverage_clipped_by_the_grid(shift):
    """A region crossing the grid's left or right edge, or containing the whole grid: the pixels
    inside it are covered all the same (nothing is lost with the part outside)."""
    from medvs.sections.coverage import polygon_coverage
    from medvs.geometry.polygon import polygon_moments

    big = np.array([[-40.0, -3.0], [40.0, -3.0], [40.0, 20.0], [-40.0, 20.0]])
    assert np.abs(polygon_coverage([big], (14, 14), 1.0, 7.0) - 1.0).max() < 1e-12
    star = _star() + [shift, 0.0]
    cov = polygon_coverage([star], (30, 28), 0.5, 14.0)          # pixels of 0.5: x within ±7
    # The part of the star inside the grid's x range [−7.25, 6.75], from the exact moments of the
    # star clipped by that strip (Sutherland–Hodgman against two vertical lines).
    clip = star
    for x0, keep in ((-7.25, np.greater_equal), (6.75, np.less_equal)):
        out = []
        for a, b in zip(clip, np.roll(clip, -1, axis=0)):
            ia, ib = keep(a[0], x0), keep(b[0], x0)
            if ia:
                out.append(a)
            if ia != ib:
                out.append(a + (x0 - a[0]) / (b[0] - a[0]) * (b - a))
        clip = np.array(out) if out else np.zeros((0, 2))
    area = polygon_moments(clip, 0)[0, 0] if len(clip) >= 3 else 0.0
    assert abs(cov.sum() * 0.25 - area) < 1e-9, (cov.sum() * 0.25, area)


def test_polygon_coverage_moves_continuously():
    """A shift by a hundredth of a pixel moves the first moment of the fractions (taken at the pixel
    centres) by that shift times the area, to within the pixel's share of the region's radius
    (16.5 px here: 6 %; measured 0.25 %): the count of pixel centres would not change at all."""
    from medvs.sections.coverage import polygon_coverage

    u = np.arange(70) - 35.0
    m = []
    for dx in (0.0, 0.01):
        cov = polygon_coverage([5 * _star() + [dx, 0.0]], (70, 70), 1.0, 35.0)
        m.append((cov.sum(), (cov * u).sum()))
    (a0, m0), (a1, m1) = m
    assert abs(a1 - a0) < 1e-12 * a0
    assert abs((m1 - m0) / (0.01 * a0) - 1) < 1 / 16.5
