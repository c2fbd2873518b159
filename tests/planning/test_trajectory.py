"""Polynomial segments, splines through via points and the Trajectory type (robokit.planning.trajectory)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.interpolate import CubicSpline

from robokit.errors import InputError, LimitError, NonFiniteError, ShapeError
from robokit.planning import Trajectory, cubic, quintic, spline
from robokit.planning import _traj_kernels as K
from robokit.planning.trajectory import shortest_polynomial_duration

THESIS_Q0 = np.array([0.0, -np.pi / 2, 0.0, -np.pi / 2, 0.0, 0.0])
THESIS_Q1 = np.array([np.pi / 4, 0.0, np.pi / 5, np.pi / 2, -np.pi / 4, np.pi / 6])
UR10E_VMAX = np.deg2rad([120.0, 120.0, 180.0, 180.0, 180.0, 180.0])
AMAX = 5.0

vec3 = st.lists(st.floats(-3.0, 3.0), min_size=3, max_size=3).map(np.array)
durations = st.floats(0.05, 10.0)


# ------------------------------------------------------------------------------------------------
# single segments


@settings(max_examples=60, deadline=None)
@given(vec3, vec3, vec3, vec3, vec3, vec3, durations)
def test_quintic_boundary_conditions_exact(q0, q1, v0, v1, a0, a1, T):
    traj = quintic(q0, q1, T, v0, v1, a0, a1)
    for t, q, v, a in ((0.0, q0, v0, a0), (T, q1, v1, a1)):
        qs, vs, as_ = traj.sample(t)
        scale = 1.0 + np.abs(q0).max() + np.abs(q1).max() + T * (np.abs(v0).max() + np.abs(v1).max()) + T * T * (np.abs(a0).max() + np.abs(a1).max())
        np.testing.assert_allclose(qs, q, atol=1e-12 * scale, rtol=0)
        np.testing.assert_allclose(vs, v, atol=1e-12 * scale / T, rtol=0)
        np.testing.assert_allclose(as_, a, atol=1e-11 * scale / T**2, rtol=0)


@settings(max_examples=60, deadline=None)
@given(vec3, vec3, vec3, vec3, durations)
def test_cubic_boundary_conditions_exact(q0, q1, v0, v1, T):
    traj = cubic(q0, q1, T, v0, v1)
    scale = 1.0 + np.abs(q0).max() + np.abs(q1).max() + T * (np.abs(v0).max() + np.abs(v1).max())
    q, v, _ = traj.sample(np.array([0.0, T]))
    np.testing.assert_allclose(q, [q0, q1], atol=1e-12 * scale, rtol=0)
    np.testing.assert_allclose(v, [v0, v1], atol=1e-12 * scale / T, rtol=0)


def test_quintic_known_values_and_rest_defaults():
    traj = quintic([0.0], [1.0], 2.0)
    q, v, a = traj.sample(np.array([0.0, 1.0, 2.0]))
    np.testing.assert_allclose(q[:, 0], [0.0, 0.5, 1.0], atol=1e-15)
    np.testing.assert_allclose(v[:, 0], [0.0, 15.0 / 16.0, 0.0], atol=1e-15)  # 15 h / (8 T)
    np.testing.assert_allclose(a[:, 0], [0.0, 0.0, 0.0], atol=1e-14)


def test_quintic_matches_roboticstoolbox_jtraj():
    rtb = pytest.importorskip("roboticstoolbox")
    t = np.linspace(0.0, 1.5, 301)
    ref = rtb.jtraj(THESIS_Q0, THESIS_Q1, t)
    q, qd, qdd = quintic(THESIS_Q0, THESIS_Q1, 1.5).sample(t)
    np.testing.assert_allclose(q, ref.q, atol=1e-12)
    np.testing.assert_allclose(qd, ref.qd, atol=1e-11)
    np.testing.assert_allclose(qdd, ref.qdd, atol=1e-10)


@pytest.mark.parametrize("maker", [cubic, quintic])
def test_derivatives_match_finite_differences(maker, rng):
    traj = maker(rng.normal(size=4), rng.normal(size=4), 1.7, rng.normal(size=4), rng.normal(size=4))
    t = np.linspace(0.01, 1.69, 37)
    q, qd, qdd = traj.sample(t)
    h = 1e-6
    np.testing.assert_allclose((traj.sample(t + h)[0] - traj.sample(t - h)[0]) / (2 * h), qd, atol=1e-7)
    np.testing.assert_allclose((traj.sample(t + h)[1] - traj.sample(t - h)[1]) / (2 * h), qdd, atol=1e-7)
    np.testing.assert_allclose((traj.sample(t + h)[2] - traj.sample(t - h)[2]) / (2 * h), traj.derivative(t, 3), atol=1e-6)
    np.testing.assert_allclose(traj.derivative(t, 0), q, atol=1e-15)
    np.testing.assert_allclose(traj.derivative(t, 2), qdd, atol=1e-12)


# ------------------------------------------------------------------------------------------------
# the thesis example


@pytest.mark.parametrize("kind", ["cubic", "quintic"])
def test_thesis_example_within_ur10e_limits(kind, tmp_path):
    T = shortest_polynomial_duration(THESIS_Q0, THESIS_Q1, UR10E_VMAX, AMAX, kind=kind)
    traj = (cubic if kind == "cubic" else quintic)(THESIS_Q0, THESIS_Q1, T)
    t, q, qd, qdd = traj.sample_uniform(1000.0)
    np.testing.assert_allclose(q[0], THESIS_Q0, atol=1e-15)
    np.testing.assert_allclose(q[-1], THESIS_Q1, atol=1e-12)
    ratio = max((np.abs(qd) / UR10E_VMAX).max(), (np.abs(qdd) / AMAX).max())
    assert ratio <= 1.0 + 1e-9
    assert ratio > 0.999  # the shortest duration makes one limit touch
    from robokit.viz import plot_trajectory

    png = plot_trajectory(traj, tmp_path / f"thesis_{kind}.png", limits=(UR10E_VMAX, AMAX))
    assert png.stat().st_size > 10_000
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@st.composite
def rest_to_rest_moves(draw):
    n = draw(st.integers(1, 6))
    fl = lambda lo, hi: st.lists(st.floats(lo, hi), min_size=n, max_size=n).map(np.array)  # noqa: E731
    q0 = draw(fl(-3.0, 3.0))
    mask = draw(st.lists(st.sampled_from([0.0, 1e-6, 1.0]), min_size=n, max_size=n).map(np.array))
    q1 = q0 + draw(fl(-4.0, 4.0)) * mask
    return q0, q1, draw(fl(0.1, 5.0)), draw(fl(0.2, 20.0)), draw(st.sampled_from(["cubic", "quintic"]))


@settings(max_examples=60, deadline=None)
@given(rest_to_rest_moves())
def test_shortest_polynomial_within_limits_and_reaches_the_goal(move):
    q0, q1, v, a, kind = move
    T = shortest_polynomial_duration(q0, q1, v, a, kind=kind)
    if np.all(q0 == q1):
        assert T == 0.0
        return
    if np.abs(q1 - q0).max() < 1e-150:  # tiny moves: exact, or (below ~1e-200 rad) a clear error
        try:
            traj = (cubic if kind == "cubic" else quintic)(q0, q1, T)
        except LimitError as exc:
            assert "duration" in str(exc)
            return
    traj = (cubic if kind == "cubic" else quintic)(q0, q1, T)
    t = np.linspace(0.0, T, 4001)
    q, qd, qdd = traj.sample(t)
    ratio = max((np.abs(qd) / v).max(), (np.abs(qdd) / a).max())
    assert ratio <= 1.0 + 1e-9
    assert ratio > 1.0 - 1e-3  # the shortest duration: one limit is (nearly) reached on the grid
    np.testing.assert_allclose(q[-1], q1, atol=1e-12 * (1.0 + np.abs(q1).max()))
    np.testing.assert_allclose(qd[[0, -1]], 0.0, atol=1e-12 * (1.0 + np.abs(v).max()))


def test_thesis_example_durations():
    # cubic: acceleration bound sqrt(6 h / a) on the wrist 1 (h = pi); quintic: sqrt(10 h / (sqrt 3 a))
    assert shortest_polynomial_duration(THESIS_Q0, THESIS_Q1, UR10E_VMAX, AMAX, "cubic") == pytest.approx(np.sqrt(6 * np.pi / 5))
    assert shortest_polynomial_duration(THESIS_Q0, THESIS_Q1, UR10E_VMAX, AMAX, "quintic") == pytest.approx(np.sqrt(10 * np.pi / (np.sqrt(3) * 5)))


# ------------------------------------------------------------------------------------------------
# splines


def test_cubic_spline_matches_scipy_clamped(rng):
    w = rng.normal(size=(7, 3))
    t = np.concatenate([[0.0], np.cumsum(rng.uniform(0.2, 2.0, 6))])
    traj = spline(w, t)
    ref = CubicSpline(t, w, bc_type="clamped")
    tt = np.linspace(0.0, t[-1], 999)
    q, qd, qdd = traj.sample(tt)
    np.testing.assert_allclose(q, ref(tt), atol=1e-12)
    np.testing.assert_allclose(qd, ref(tt, 1), atol=1e-12)
    np.testing.assert_allclose(qdd, ref(tt, 2), atol=1e-11)


def _one_sided(traj, k):
    """(q, qd, qdd) at the end of segment k and at the start of segment k + 1 from the coefficients."""
    c = traj.coeffs
    T = traj.breaks[k + 1] - traj.breaks[k]
    p = np.arange(c.shape[1])
    end = [
        (c[k] * (T ** p)[:, None]).sum(axis=0),
        (c[k, 1:] * (p[1:] * T ** (p[1:] - 1))[:, None]).sum(axis=0),
        (c[k, 2:] * (p[2:] * (p[2:] - 1) * T ** (p[2:] - 2))[:, None]).sum(axis=0),
    ]
    start = [c[k + 1, 0], c[k + 1, 1], 2 * c[k + 1, 2]]
    return end, start


@pytest.mark.parametrize("kind", ["cubic", "quintic"])
def test_spline_continuity_and_interpolation(kind, rng):
    w = rng.normal(size=(6, 4))
    t = np.concatenate([[0.0], np.cumsum(rng.uniform(0.3, 1.5, 5))])
    traj = spline(w, t, kind=kind)
    q, qd, _ = traj.sample(t)
    np.testing.assert_allclose(q, w, atol=1e-12)
    np.testing.assert_allclose(qd[[0, -1]], 0.0, atol=1e-12)
    for k in range(len(t) - 2):
        end, start = _one_sided(traj, k)
        for order in range(3):
            np.testing.assert_allclose(end[order], start[order], atol=1e-9, err_msg=f"order {order} at knot {k + 1}")


def test_quintic_spline_uses_given_via_velocities(rng):
    w = rng.normal(size=(4, 2))
    vv = rng.normal(size=(2, 2))
    traj = spline(w, [0.0, 1.0, 2.0, 3.5], kind="quintic", via_velocities=vv, v0=[0.1, 0.2], v1=[-0.3, 0.0])
    _, qd, qdd = traj.sample(np.array([0.0, 1.0, 2.0, 3.5]))
    np.testing.assert_allclose(qd, [[0.1, 0.2], vv[0], vv[1], [-0.3, 0.0]], atol=1e-12)
    np.testing.assert_allclose(qdd[[0, -1]], 0.0, atol=1e-12)


def test_quintic_spline_heuristic_stops_where_motion_reverses():
    traj = spline([[0.0], [1.0], [0.5], [2.0]], kind="quintic")
    _, qd, _ = traj.sample(np.array([1.0, 2.0]))
    assert qd[0, 0] == 0.0  # slope changes sign at the first via point
    assert qd[1, 0] == 0.0


@pytest.mark.parametrize("kind", ["cubic", "quintic"])
def test_repeated_waypoints_work(kind):
    w = np.array([[0.0, 1.0], [0.5, 1.0], [0.5, 1.0], [0.5, 1.0], [1.0, 0.0]])
    traj = spline(w, kind=kind)
    q, _, _ = traj.sample(np.arange(5.0))
    np.testing.assert_allclose(q, w, atol=1e-12)
    assert np.isfinite(traj.sample_uniform(100.0)[1]).all()


# ------------------------------------------------------------------------------------------------
# Trajectory type


def test_sample_shapes_and_order():
    traj = spline(np.random.default_rng(3).normal(size=(5, 3)))
    q, qd, qdd = traj.sample(1.3)
    assert q.shape == qd.shape == qdd.shape == (3,)
    t = np.array([3.9, 0.1, 2.5, 2.5, 0.0, 4.0])
    Q, _, _ = traj.sample(t)
    assert Q.shape == (6, 3)
    for i, ti in enumerate(t):
        np.testing.assert_allclose(Q[i], traj.sample(ti)[0], atol=1e-15)


def test_sample_uniform_ticks():
    traj = cubic([0.0], [1.0], 1.234)
    t, q, qd, qdd = traj.sample_uniform(100.0)
    assert t[0] == 0.0 and t[-1] == pytest.approx(1.234, abs=0)
    np.testing.assert_allclose(np.diff(t[:-1]), 0.01, atol=1e-12)
    assert q.shape == (len(t), 1)
    t2, *_ = cubic([0.0], [1.0], 1.5).sample_uniform(1000.0)
    assert len(t2) == 1501 and t2[-1] == 1.5


@pytest.mark.parametrize("n_coeffs", [1, 3, 4, 6, 7, 9])
def test_kernels_match_numpy_twins(rng, n_coeffs):
    breaks = np.concatenate([[0.0], np.cumsum(rng.uniform(0.1, 1.0, 9))])
    coeffs = rng.normal(size=(9, n_coeffs, 4))
    t = rng.uniform(0.0, breaks[-1], 500)
    t[:3] = [0.0, breaks[-1], breaks[4]]
    q = np.empty((500, 4))
    qd = np.empty_like(q)
    qdd = np.empty_like(q)
    K.pp_sample(breaks, coeffs, t, q, qd, qdd)
    ref = K.pp_sample_numpy(breaks, coeffs, t)
    for a, b in zip((q, qd, qdd), ref):
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12)
    for order in range(5):
        out = np.empty((500, 4))
        K.pp_derivative(breaks, coeffs, t, order, out)
        np.testing.assert_allclose(out, K.pp_derivative_numpy(breaks, coeffs, t, order), rtol=1e-12, atol=1e-10)
    # sorted times take the run-by-run path: the same values
    ts = np.sort(t)
    K.pp_sample(breaks, coeffs, ts, q, qd, qdd)
    for a, b in zip((q, qd, qdd), K.pp_sample_numpy(breaks, coeffs, ts)):
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12)


def test_quintic_kernel_matches_numpy_twin(rng):
    from robokit.planning.trajectory import _hermite_quintic

    args = [rng.normal(size=5) for _ in range(6)]
    out = np.empty((6, 5))
    K.hermite_quintic(*args, 1.3, out)
    np.testing.assert_allclose(out, _hermite_quintic(*args, 1.3), rtol=1e-13, atol=1e-13)


# ------------------------------------------------------------------------------------------------
# bad input


@pytest.mark.parametrize("duration", [0.0, -1.0])
def test_non_positive_duration_raises(duration):
    with pytest.raises(LimitError, match="duration"):
        cubic([0.0], [1.0], duration)
    with pytest.raises(LimitError, match="duration"):
        quintic([0.0], [1.0], duration)


def test_bad_inputs_raise():
    with pytest.raises(NonFiniteError, match="duration"):
        cubic([0.0], [1.0], np.nan)
    with pytest.raises(NonFiniteError, match="q1"):
        quintic([0.0, 0.0], [np.nan, 1.0], 1.0)
    with pytest.raises(ShapeError, match="q1"):
        cubic([0.0, 0.0], [1.0], 1.0)
    for maker in (cubic, quintic):  # not broadcastable: must still be a ShapeError naming q1
        with pytest.raises(ShapeError, match="q1"):
            maker([0.0, 0.0], [1.0, 2.0, 3.0], 1.0)
        with pytest.raises(ShapeError, match="q0"):
            maker([], [], 1.0)
    with pytest.raises(ShapeError, match="v0"):
        quintic([0.0, 0.0], [1.0, 1.0], 1.0, v0=[0.0])
    with pytest.raises(ShapeError, match="at least two"):
        spline([[0.0, 1.0]])
    with pytest.raises(NonFiniteError, match="waypoints"):
        spline([[0.0], [np.inf]])
    with pytest.raises(LimitError, match="times"):
        spline([[0.0], [1.0], [2.0]], [0.0, 1.0, 1.0])
    with pytest.raises(LimitError, match="times"):
        spline([[0.0], [1.0]], [0.5, 1.0])
    with pytest.raises(ShapeError, match="times"):
        spline([[0.0], [1.0]], [0.0, 1.0, 2.0])
    with pytest.raises(InputError, match="kind"):
        spline([[0.0], [1.0]], kind="septic")
    with pytest.raises(InputError, match="via_velocities"):
        spline([[0.0], [1.0], [2.0]], via_velocities=[[0.0]])
    with pytest.raises(ShapeError, match="via_velocities"):
        spline([[0.0], [1.0], [2.0]], kind="quintic", via_velocities=[[0.0], [1.0]])
    traj = cubic([0.0], [1.0], 1.0)
    with pytest.raises(LimitError, match="t"):
        traj.sample(1.01)
    with pytest.raises(LimitError, match="t"):
        traj.sample(np.array([-0.1, 0.5]))
    with pytest.raises(NonFiniteError, match="t"):
        traj.sample(np.nan)
    with pytest.raises(LimitError, match="rate_hz"):
        traj.sample_uniform(0.0)
    with pytest.raises(InputError, match="order"):
        traj.derivative(0.5, -1)
    with pytest.raises(LimitError, match="breaks"):
        Trajectory(np.array([0.0, 1.0, 0.5]), np.zeros((2, 2, 1)))
    with pytest.raises(ShapeError, match="coeffs"):
        Trajectory(np.array([0.0, 1.0]), np.zeros((2, 2, 1)))
    with pytest.raises(LimitError, match="vmax"):
        shortest_polynomial_duration([0.0], [1.0], 0.0, 1.0)


# ------------------------------------------------------------------------------------------------
# every constructor: analytic derivatives and continuity


def _all_kinds():
    from robokit.planning import double_s, time_optimal, trapezoidal

    w = np.random.default_rng(5).uniform(-1.5, 1.5, (5, 3))
    return {
        # name: (trajectory, highest order that is continuous across segments)
        "spline": (spline(w), 2),
        "quintic spline": (spline(w, kind="quintic"), 2),
        "double_s": (double_s(w[0], w[1], 1.0, 3.0, 20.0), 2),
        "trapezoidal": (trapezoidal(w, 1.0, 3.0), 1),
        "time_optimal": (time_optimal(w, 1.0, 3.0, n_grid=200), 1),
    }


@pytest.mark.parametrize("name", ["spline", "quintic spline", "double_s", "trapezoidal", "time_optimal"])
def test_every_kind_derivatives_and_continuity(name):
    traj, continuous = _all_kinds()[name]
    b = traj.breaks
    # analytic derivatives against central differences, inside segments
    mids = 0.5 * (b[:-1] + b[1:])
    h = 1e-3 * np.diff(b).min()
    q, qd, qdd = traj.sample(mids)
    fd1 = (traj.sample(mids + h)[0] - traj.sample(mids - h)[0]) / (2 * h)
    fd2 = (traj.sample(mids + h)[1] - traj.sample(mids - h)[1]) / (2 * h)
    np.testing.assert_allclose(fd1, qd, rtol=1e-5, atol=1e-6 * (1 + np.abs(qd).max()))
    np.testing.assert_allclose(fd2, qdd, rtol=1e-4, atol=1e-5 * (1 + np.abs(qdd).max()))
    # one-sided values at every interior break agree up to the continuous order
    c = traj.coeffs
    p = np.arange(c.shape[1])
    for k in range(len(b) - 2):
        T = b[k + 1] - b[k]
        for order in range(continuous + 1):
            f = np.array([np.prod(np.arange(d, d - order, -1)) if d >= order else 0.0 for d in p])
            end = (c[k] * (f * T ** np.maximum(p - order, 0))[:, None]).sum(axis=0)
            start = c[k + 1, order] * np.prod(np.arange(1, order + 1))
            scale = 1.0 + np.abs(end).max()
            np.testing.assert_allclose(end, start, atol=1e-8 * scale, err_msg=f"{name}: order {order} at break {k + 1}")


@pytest.mark.parametrize("kind", ["cubic", "quintic"])
def test_tiny_moves_stay_within_limits_or_raise(kind):
    # a 4.6e-130 rad move lasts 5e-65 s: T**5 would be subnormal and the quintic 6 % over its limit
    make = cubic if kind == "cubic" else quintic
    for h in (4.6e-130, 1e-190):
        q0, q1 = np.zeros(2), np.array([h, -0.5 * h])
        T = shortest_polynomial_duration(q0, q1, 1.0, 1.0, kind=kind)
        _, qd, qdd = make(q0, q1, T).sample(np.linspace(0.0, T, 2001))
        ratio = max(np.abs(qd).max(), np.abs(qdd).max())
        assert 1.0 - 1e-3 < ratio <= 1.0 + 1e-9
    if kind == "quintic":  # 1e-300 rad: the coefficients (~ h / T^5) are beyond float64
        T = shortest_polynomial_duration([0.0], [1e-300], 1.0, 1.0, kind=kind)
        with pytest.raises(LimitError, match="duration"):
            make([0.0], [1e-300], T)
