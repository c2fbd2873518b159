"""Joint trajectories as piecewise polynomials: cubic and quintic segments and splines through via points.

Idea
    Every trajectory robokit makes, from a single cubic to a time-optimal or jerk-limited move, is
    one :class:`Trajectory`: a list of time breakpoints and, on each interval between them, one
    polynomial per joint in the local time ``tau = t - breaks[k]``. A polynomial of degree three
    fixes position and velocity at both ends of a segment, one of degree five also the
    accelerations. Through several via points a *cubic spline* chooses the velocities at the via
    points so that the acceleration is continuous too (a tridiagonal system), with the end
    velocities clamped (zero by default); the *quintic* version takes the via velocities from the
    caller (or a heuristic) and is continuous up to the acceleration by construction.

Steps
    :func:`cubic`       one segment, ``q, qd`` given at both ends (Biagiotti and Melchiorri 2.1.2)
    :func:`quintic`     one segment, ``q, qd, qdd`` given at both ends (ibid. 2.1.4)
    :func:`spline`      through via points: ``kind="cubic"`` solves the C2 conditions for the via
                        velocities (ibid. 4.4.1, clamped ends); ``kind="quintic"`` uses the given
                        or heuristic via velocities (ibid. 4.2) and via accelerations
    :class:`Trajectory` evaluation: ``sample(t) -> (q, qd, qdd)``, ``derivative(t, order)``,
                        ``sample_uniform(rate_hz)``; the loops run in
                        :mod:`robokit.planning._traj_kernels`

Symbols
    ``q0, q1``   (n,) rad           start and end positions
    ``v0, v1``   (n,) rad/s         start and end velocities (zero when None)
    ``a0, a1``   (n,) rad/s^2       start and end accelerations (zero when None)
    ``T``        s                  segment duration (``duration``)
    ``h``        (n,) rad           displacement ``q1 - q0``
    ``breaks``   (K + 1,) s         segment boundaries, ``breaks[0] = 0``
    ``coeffs``   (K, D + 1, n)      polynomial coefficients, lowest power first

Conventions
    Joint vectors in rad (or m for prismatic joints), times in s from the start of the motion;
    angles are taken as given (no wrapping: a move from -3 to 3 rad turns through 0). A
    trajectory is defined on ``[0, duration]``; sampling outside raises :class:`~robokit.errors.LimitError`.

References
    L. Biagiotti, C. Melchiorri, *Trajectory Planning for Automatic Machines and Robots*,
    Springer 2008, ch. 2 (polynomials) and ch. 4 (multipoint trajectories, splines).
    B. Siciliano et al., *Robotics: Modelling, Planning and Control*, Springer 2009, ch. 4.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.linalg import solve_banded

from robokit._validation import check_array, check_vector, check_positive_scalar
from robokit.errors import InputError, LimitError, NonFiniteError, ShapeError
from robokit.planning import _traj_kernels as _k

__all__ = ["Trajectory", "cubic", "quintic", "spline", "shortest_polynomial_duration"]

#: Relative slack on ``[0, duration]`` for sampling times (absorbs rounding of ``k / rate``).
TIME_TOL = 1e-12


@dataclass(frozen=True, eq=False, repr=False)
class Trajectory:
    """A joint trajectory on ``[0, duration]``: piecewise polynomials in time, or a timed path.

    Attributes
    ----------
    breaks : ndarray, shape (K + 1,), s
        Segment boundaries, strictly increasing, ``breaks[0] == 0``; ``[0, 0]`` (one segment) is
        the motionless trajectory of duration 0 that a zero-length move gives.
    coeffs : ndarray, shape (K, D + 1, n)
        Coefficients of segment ``k``, lowest power first, in ``tau = t - breaks[k]``. When
        ``path`` is set, ``n == 1`` and they describe the path parameter ``s(t)``.
    kind : str
        What made it (``"cubic"``, ``"spline"``, ``"double_s"``, ...), for reports.
    path : callable or None
        ``path(s, nu)`` on [0, 1] (nu-th derivative, (len(s), n)) for a trajectory given as a
        timed geometric path ``q(t) = path(s(t))``; None for plain piecewise polynomials.
    n_joints : int
        Number of joints ``n``.

    Examples
    --------
    >>> import numpy as np
    >>> traj = cubic([0.0, 0.0], [1.0, -1.0], 2.0)
    >>> traj
    Trajectory(kind='cubic', n_joints=2, duration=2 s, segments=1, degree=3)
    >>> q, qd, qdd = traj.sample(1.0)
    >>> np.round(q, 6).tolist(), np.round(qd, 6).tolist()
    ([0.5, -0.5], [0.75, -0.75])
    """

    breaks: np.ndarray
    coeffs: np.ndarray
    kind: str = "piecewise polynomial"
    path: object = None
    n_joints: int = field(init=False)

    def __post_init__(self):
        breaks = check_vector("breaks", self.breaks).copy()  # own copies: frozen without touching the caller's
        coeffs = check_array("coeffs", self.coeffs, (None, None, None)).copy()
        if breaks.shape[0] < 2 or coeffs.shape[0] != breaks.shape[0] - 1:
            raise ShapeError(f"coeffs: expected {breaks.shape[0] - 1} segments for {breaks.shape[0]} breaks, got {coeffs.shape}")
        motionless = breaks.shape[0] == 2 and breaks[1] == 0.0
        if breaks[0] != 0.0 or (np.any(np.diff(breaks) <= 0.0) and not motionless):
            raise LimitError("breaks: expected strictly increasing times starting at 0")
        breaks.setflags(write=False)
        coeffs.setflags(write=False)
        object.__setattr__(self, "breaks", breaks)
        object.__setattr__(self, "coeffs", coeffs)
        n = coeffs.shape[2]
        if self.path is not None:
            if n != 1:
                raise ShapeError(f"coeffs: a timed path needs s(t) with one column, got {coeffs.shape}")
            n = int(np.atleast_2d(self.path(np.zeros(1), 0)).shape[-1])
        object.__setattr__(self, "n_joints", int(n))

    @classmethod
    def _trusted(cls, breaks: np.ndarray, coeffs: np.ndarray, kind: str) -> "Trajectory":
        """Build from arrays a robokit constructor has already checked (no copies, no checks)."""
        self = object.__new__(cls)
        breaks.setflags(write=False)
        coeffs.setflags(write=False)
        object.__setattr__(self, "breaks", breaks)
        object.__setattr__(self, "coeffs", coeffs)
        object.__setattr__(self, "kind", kind)
        object.__setattr__(self, "path", None)
        object.__setattr__(self, "n_joints", int(coeffs.shape[2]))
        return self

    def __repr__(self) -> str:
        return (
            f"Trajectory(kind={self.kind!r}, n_joints={self.n_joints}, duration={self.duration:.6g} s, "
            f"segments={self.coeffs.shape[0]}, degree={self.coeffs.shape[1] - 1}{', timed path' if self.path is not None else ''})"
        )

    @property
    def duration(self) -> float:
        """Total time, s."""
        return float(self.breaks[-1])

    def _times(self, t) -> tuple[np.ndarray, bool]:
        T = float(self.breaks[-1])
        slack = TIME_TOL * max(1.0, T)
        if type(t) is np.ndarray and t.dtype == np.float64 and t.ndim == 1 and t.size and t.flags.c_contiguous:
            lo = t.min()
            hi = t.max()
            if lo >= 0.0 and hi <= T:  # also false for NaN
                return t, False
        scalar = np.ndim(t) == 0
        flat = check_array("t", np.atleast_1d(t))
        if flat.ndim != 1:
            raise ShapeError(f"t: expected a scalar or shape (T,), got {flat.shape}")
        if flat.size and (flat.min() < -slack or flat.max() > T + slack):
            raise LimitError(f"t: expected times in [0, {T:.9g}] s, got [{flat.min():.9g}, {flat.max():.9g}]")
        return np.clip(flat, 0.0, T), scalar

    def sample(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position, velocity and acceleration at time(s) ``t``.

        Parameters
        ----------
        t : float or ndarray, shape (T,), s
            Times in ``[0, duration]``, in any order (sorted is fastest).

        Returns
        -------
        q, qd, qdd : ndarray, shape (n,) each for a scalar ``t``, (T, n) each for an array; rad, rad/s, rad/s^2

        Examples
        --------
        >>> traj = quintic([0.0], [1.0], 1.0)
        >>> [float(x[0]) for x in traj.sample(0.5)]
        [0.5, 1.875, 0.0]
        """
        tt, scalar = self._times(t)
        if self.path is None:
            q = np.empty((tt.shape[0], self.n_joints))
            qd = np.empty_like(q)
            qdd = np.empty_like(q)
            _k.pp_sample(self.breaks, self.coeffs, tt, q, qd, qdd)
        else:
            s = np.empty((tt.shape[0], 1))
            sd = np.empty_like(s)
            sdd = np.empty_like(s)
            _k.pp_sample(self.breaks, self.coeffs, tt, s, sd, sdd)
            ss = np.clip(s[:, 0], 0.0, 1.0)
            dq = np.atleast_2d(self.path(ss, 1))
            q = np.atleast_2d(self.path(ss, 0))
            qd = dq * sd
            qdd = dq * sdd + np.atleast_2d(self.path(ss, 2)) * sd**2
        if scalar:
            return q[0], qd[0], qdd[0]
        return q, qd, qdd

    def derivative(self, t, order: int) -> np.ndarray:
        """The ``order``-th time derivative (0 position, 1 velocity, 2 acceleration, 3 jerk, ...).

        Parameters
        ----------
        t : float or ndarray, shape (T,), s
        order : int, >= 0 (at most 2 for a timed path)

        Returns
        -------
        ndarray, shape (n,) or (T, n)

        Examples
        --------
        >>> float(cubic([0.0], [1.0], 1.0).derivative(0.0, 3)[0])  # jerk 6 c3 = -12 h / T^3
        -12.0
        """
        if not isinstance(order, (int, np.integer)) or order < 0:
            raise InputError(f"order: expected a non-negative int, got {order!r}")
        if self.path is not None:
            if order > 2:
                raise InputError(f"order: a timed path gives derivatives up to 2, got {order}")
            return self.sample(t)[order]
        tt, scalar = self._times(t)
        out = np.empty((tt.shape[0], self.n_joints))
        _k.pp_derivative(self.breaks, self.coeffs, tt, int(order), out)
        return out[0] if scalar else out

    def sample_uniform(self, rate_hz: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Samples at ``t = k / rate_hz`` from 0 up to the duration, plus the end time if it falls between ticks.

        Parameters
        ----------
        rate_hz : float, > 0, Hz

        Returns
        -------
        t : ndarray, shape (T,), s
        q, qd, qdd : ndarray, shape (T, n) each

        Examples
        --------
        >>> t, q, qd, qdd = cubic([0.0], [1.0], 1.0).sample_uniform(4.0)
        >>> t.tolist(), q[:, 0].tolist()
        ([0.0, 0.25, 0.5, 0.75, 1.0], [0.0, 0.15625, 0.5, 0.84375, 1.0])
        """
        rate = check_positive_scalar("rate_hz", rate_hz)
        n_ticks = int(np.floor(self.duration * rate * (1.0 + 1e-12))) + 1
        t = np.arange(n_ticks) / rate
        t = t[t <= self.duration]
        if self.duration - t[-1] > TIME_TOL * max(1.0, self.duration):
            t = np.append(t, self.duration)
        else:
            t[-1] = min(t[-1], self.duration)
        q, qd, qdd = self.sample(t)
        return t, q, qd, qdd


# ------------------------------------------------------------------------------------------------
# single segments


_ZEROS: dict = {}


def _end_vector(name: str, value, n: int) -> np.ndarray:
    if value is None:
        z = _ZEROS.get(n)
        if z is None:
            z = _ZEROS[n] = np.zeros(n)
            z.setflags(write=False)
        return z
    return check_vector(name, value, n)


def _hermite_cubic(q0, q1, v0, v1, T):
    """Coefficients (4, n) of the cubic with q, qd given at tau = 0 and tau = T (T > 0)."""
    h = q1 - q0  # powers of T one at a time (T**k of a tiny move's duration would be subnormal)
    return np.stack([q0, v0, (3.0 * h - (2.0 * v0 + v1) * T) / T / T, (-2.0 * h + (v0 + v1) * T) / T / T / T])


def _hermite_quintic(q0, q1, v0, v1, a0, a1, T):
    """Coefficients (6, n) of the quintic with q, qd, qdd given at tau = 0 and tau = T (T > 0)."""
    h = q1 - q0
    c3 = 0.5 * (20.0 * h - (8.0 * v1 + 12.0 * v0) * T - (3.0 * a0 - a1) * T**2) / T / T / T
    c4 = 0.5 * (-30.0 * h + (14.0 * v1 + 16.0 * v0) * T + (3.0 * a0 - 2.0 * a1) * T**2) / T / T / T / T
    c5 = 0.5 * (12.0 * h - 6.0 * (v1 + v0) * T + (a1 - a0) * T**2) / T / T / T / T / T
    return np.stack([q0, v0, 0.5 * a0, c3, c4, c5])


def _check_representable(c, T):
    """A segment's coefficients grow like h / T^k: for durations below about 1e-60 s (moves of
    1e-200 rad at their shortest duration) they leave the float range."""
    if not np.isfinite(c).all():
        raise LimitError(f"duration: {T!r} s is too short for these end conditions: the polynomial's "
                         "coefficients overflow float64")


def _segment_ends(q0, q1, duration):
    q0 = check_vector("q0", q0)
    q1 = check_vector("q1", q1)
    if q0.shape[0] < 1:
        raise ShapeError(f"q0: expected at least one joint, got shape {q0.shape}")
    if q1.shape != q0.shape:
        raise ShapeError(f"q1: expected shape {q0.shape} like q0, got {q1.shape}")
    if not np.isfinite(q0 - q1).all():
        raise NonFiniteError("q0, q1: contain NaN or inf")
    return q0, q1, check_positive_scalar("duration", duration)


def cubic(q0, q1, duration, v0=None, v1=None) -> Trajectory:
    """A cubic polynomial segment with position and velocity given at both ends.

    Parameters
    ----------
    q0, q1 : ndarray, shape (n,), rad
        Start and end positions.
    duration : float, > 0, s
    v0, v1 : ndarray, shape (n,), rad/s, optional
        Start and end velocities; zero when None (rest to rest).

    Returns
    -------
    Trajectory
        One segment; its acceleration jumps from 0 at rest to ``6 h / T^2`` at ``t = 0``.

    Examples
    --------
    >>> q, qd, _ = cubic([0.0, 1.0], [1.0, 1.0], 2.0).sample(2.0)
    >>> q.tolist(), qd.tolist()
    ([1.0, 1.0], [0.0, 0.0])
    """
    q0, q1, T = _segment_ends(q0, q1, duration)
    n = q0.shape[0]
    c = _hermite_cubic(q0, q1, _end_vector("v0", v0, n), _end_vector("v1", v1, n), T)
    _check_representable(c, T)
    return Trajectory(np.array([0.0, T]), c[None], kind="cubic")


def quintic(q0, q1, duration, v0=None, v1=None, a0=None, a1=None) -> Trajectory:
    """A quintic polynomial segment with position, velocity and acceleration given at both ends.

    Parameters
    ----------
    q0, q1 : ndarray, shape (n,), rad
    duration : float, > 0, s
    v0, v1 : ndarray, shape (n,), rad/s, optional (zero when None)
    a0, a1 : ndarray, shape (n,), rad/s^2, optional (zero when None)

    Returns
    -------
    Trajectory
        One segment; with the defaults the same curve as roboticstoolbox's ``jtraj``.

    Examples
    --------
    >>> traj = quintic([0.0], [2.0], 1.0)
    >>> float(traj.sample(0.5)[1][0])  # peak velocity 15 h / (8 T)
    3.75
    """
    q0, q1, T = _segment_ends(q0, q1, duration)
    n = q0.shape[0]
    c = np.empty((1, 6, n))
    _k.hermite_quintic(
        q0, q1,
        _end_vector("v0", v0, n), _end_vector("v1", v1, n),
        _end_vector("a0", a0, n), _end_vector("a1", a1, n), T, c[0],
    )
    _check_representable(c, T)
    return Trajectory._trusted(np.array([0.0, T]), c, "quintic")


def shortest_polynomial_duration(q0, q1, vmax, amax, kind: str = "quintic") -> float:
    """The shortest duration of a rest-to-rest cubic or quintic from q0 to q1 within vmax and amax.

    Peak values of the rest-to-rest polynomials with ``h = |q1 - q0|``: cubic ``1.5 h / T`` and
    ``6 h / T^2`` (at the ends); quintic ``15 h / (8 T)`` and ``10 h / (sqrt(3) T^2)``.

    Parameters
    ----------
    q0, q1 : ndarray, shape (n,), rad
    vmax, amax : float or ndarray, shape (n,), > 0
    kind : {"cubic", "quintic"}

    Returns
    -------
    float, s (0 if q0 == q1)

    Examples
    --------
    >>> round(shortest_polynomial_duration([0.0], [1.0], vmax=1.0, amax=100.0, kind="cubic"), 6)
    1.5
    """
    q0 = check_vector("q0", q0)
    q1 = check_vector("q1", q1, q0.shape[0])
    n = q0.shape[0]
    v = check_vector("vmax", np.broadcast_to(vmax, (n,)) if np.ndim(vmax) == 0 else vmax, n)
    a = check_vector("amax", np.broadcast_to(amax, (n,)) if np.ndim(amax) == 0 else amax, n)
    if np.any(v <= 0.0) or np.any(a <= 0.0):
        raise LimitError("vmax, amax: expected positive limits")
    if kind == "cubic":
        kv, ka = 1.5, 6.0
    elif kind == "quintic":
        kv, ka = 15.0 / 8.0, 10.0 / np.sqrt(3.0)
    else:
        raise InputError(f"kind: expected 'cubic' or 'quintic', got {kind!r}")
    h = np.abs(q1 - q0)
    return float(max(np.max(kv * h / v), np.max(np.sqrt(ka * h / a))))


# ------------------------------------------------------------------------------------------------
# through via points


def check_waypoints(name: str, waypoints) -> np.ndarray:
    """(M, n) finite waypoints with M >= 2 and n >= 1."""
    w = check_array(name, waypoints, (None, None))
    if w.shape[0] < 2:
        raise ShapeError(f"{name}: expected at least two waypoints (M, n) with M >= 2, got {w.shape}")
    if w.shape[1] < 1:
        raise ShapeError(f"{name}: expected at least one joint, got {w.shape}")
    return w


def _check_times(times, m: int) -> np.ndarray:
    if times is None:
        return np.arange(m, dtype=float)
    t = check_vector("times", times, m)
    if t[0] != 0.0:
        raise LimitError(f"times: expected the first time to be 0, got {t[0]!r}")
    if np.any(np.diff(t) <= 0.0):
        raise LimitError("times: expected strictly increasing times (every segment needs a positive duration)")
    return t


def _cubic_spline_velocities(w, t, v0, v1):
    """Via velocities (M, n) of the C2 cubic spline with clamped end velocities (Biagiotti 4.4.1)."""
    m = w.shape[0]
    v = np.empty_like(w)
    v[0] = v0
    v[-1] = v1
    if m == 2:
        return v
    h = np.diff(t)  # (M - 1,)
    # row k (interior knot k = 1..M-2): h[k] v[k-1] + 2 (h[k-1] + h[k]) v[k] + h[k-1] v[k+1] = rhs
    rhs = 3.0 * (h[:-1, None] / h[1:, None] * (w[2:] - w[1:-1]) + h[1:, None] / h[:-1, None] * (w[1:-1] - w[:-2]))
    rhs[0] -= h[1] * v0
    rhs[-1] -= h[-2] * v1
    ab = np.zeros((3, m - 2))
    ab[0, 1:] = h[:-2]  # super-diagonal: coefficient of v[k+1] in row k is h[k-1]
    ab[1] = 2.0 * (h[:-1] + h[1:])
    ab[2, :-1] = h[2:]  # sub-diagonal: coefficient of v[k-1] in row k is h[k]
    v[1:-1] = solve_banded((1, 1), ab, rhs)
    return v


def _heuristic_velocities(w, t):
    """Via velocities by the slope heuristic (Biagiotti 4.2): 0 where the slope changes sign, else the mean slope."""
    d = np.diff(w, axis=0) / np.diff(t)[:, None]
    v = np.zeros_like(w)
    mean = 0.5 * (d[:-1] + d[1:])
    v[1:-1] = np.where(np.sign(d[:-1]) == np.sign(d[1:]), mean, 0.0)
    return v


def spline(waypoints, times=None, *, kind: str = "cubic", v0=None, v1=None, via_velocities=None) -> Trajectory:
    """A trajectory through via points: a C2 cubic spline, or quintic segments with chosen via velocities.

    Parameters
    ----------
    waypoints : ndarray, shape (M, n), rad
        Positions to pass through, M >= 2; repeated identical waypoints are allowed.
    times : ndarray, shape (M,), s, optional
        Passing times, ``times[0] == 0``, strictly increasing; one second per segment when None.
    kind : {"cubic", "quintic"}
        ``"cubic"``: velocity and acceleration continuous, via velocities from the C2 conditions.
        ``"quintic"``: via velocities ``via_velocities`` (or the slope heuristic: zero where the
        motion reverses, else the mean of the neighbouring slopes) and via accelerations the mean
        of the neighbouring velocity slopes; end accelerations zero.
    v0, v1 : ndarray, shape (n,), rad/s, optional
        Clamped end velocities (zero when None: rest to rest).
    via_velocities : ndarray, shape (M - 2, n), rad/s, optional
        Only for ``kind="quintic"``.

    Returns
    -------
    Trajectory
        ``M - 1`` segments, ``q(times[k]) == waypoints[k]``.

    Examples
    --------
    >>> traj = spline([[0.0], [1.0], [0.0]], [0.0, 1.0, 2.0])
    >>> [round(float(x[0]), 6) for x in traj.sample(1.0)]
    [1.0, 0.0, -6.0]
    """
    w = check_waypoints("waypoints", waypoints)
    m, n = w.shape
    t = _check_times(times, m)
    v_start = _end_vector("v0", v0, n)
    v_end = _end_vector("v1", v1, n)
    h = np.diff(t)
    if kind == "cubic":
        if via_velocities is not None:
            raise InputError("via_velocities: only for kind='quintic' (a C2 cubic spline fixes its via velocities)")
        v = _cubic_spline_velocities(w, t, v_start, v_end)
        coeffs = np.stack([_hermite_cubic(w[k], w[k + 1], v[k], v[k + 1], h[k]) for k in range(m - 1)])
    elif kind == "quintic":
        if via_velocities is None:
            v = _heuristic_velocities(w, t)
        else:
            v = np.zeros_like(w)
            v[1:-1] = check_array("via_velocities", via_velocities, (m - 2, n))
        v[0] = v_start
        v[-1] = v_end
        acc = np.zeros_like(w)
        if m > 2:
            dv = np.diff(v, axis=0) / h[:, None]
            acc[1:-1] = 0.5 * (dv[:-1] + dv[1:])
        coeffs = np.stack([
            _hermite_quintic(w[k], w[k + 1], v[k], v[k + 1], acc[k], acc[k + 1], h[k]) for k in range(m - 1)
        ])
    else:
        raise InputError(f"kind: expected 'cubic' or 'quintic', got {kind!r}")
    return Trajectory(t, coeffs, kind=f"{kind} spline")
