"""RRT-Connect (Kuffner and LaValle 2000): two trees in joint space that grow toward each other.

Idea
    One tree grows from the start, the other from the goal(s). Each iteration draws a uniform
    sample ``q_rand``; tree A *extends* one step of at most ``range`` toward it (EXTEND); if that
    step is collision-free, tree B *connects* greedily toward the new node, repeating steps until it
    reaches it (the trees meet: a path) or is blocked. Then the trees swap roles. The greedy connect
    is what makes RRT-Connect fast in the open spaces of typical arm problems. Several goals
    (every IK solution of a goal pose) are simply several roots of the goal tree: the first one
    reached solves the problem.

    The whole extend / connect loop runs in one numba kernel over the sphere checker
    (``_collision_kernels.rrt_connect``); Python draws the samples from the seeded generator in
    chunks, calls the kernel, and checks the time limit between chunks. Same seed, same path.

Steps
    :func:`rrt_connect`      run the planner: (path (M, n) or None, :class:`RRTStats`)
    ``rrt_connect`` kernel   EXTEND + CONNECT for a chunk of samples, trees in preallocated arrays
    ``kd_nearest`` kernel    the nearest tree node of a sample: an incremental k-d tree per tree
                             (exact; :func:`nearest_reference` is its numpy twin), O(log N) per
                             query instead of the O(N) scan that dominated long runs
    :func:`extract_path`     follow the parents from the meeting nodes back to both roots

Symbols
    ``q_start`` (n,), ``goals`` (k, n) rad; ``range`` rad: longest tree edge (Euclidean);
    the motion of each edge is validated by the checker at its joint (rad) and point (m)
    resolutions (:class:`robokit.planning.spheres.SphereChecker`).

References
    J. J. Kuffner, S. M. LaValle, "RRT-Connect: An efficient approach to single-query path
    planning", ICRA 2000.
    J. H. Friedman, J. L. Bentley, R. A. Finkel, "An algorithm for finding best matches in
    logarithmic expected time", ACM TOMS 3(3), 1977 (the k-d tree search).
    W. Thomason, Z. Kingston, L. E. Kavraki, "Motions in Microseconds via Vectorized
    Sampling-Based Planning", ICRA 2024 (the same loop over sphere checks).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from robokit._validation import as_generator, check_array
from robokit.errors import InputError
from robokit.planning import _collision_kernels as K
from robokit.planning.space import JointSpace

__all__ = ["RRTParams", "RRTStats", "rrt_connect", "extract_path"]


@dataclass(frozen=True)
class RRTParams:
    """Parameters of RRT-Connect.

    Attributes
    ----------
    range : float or None, rad
        Longest edge added to a tree (Euclidean); None: 0.2 x the diagonal of the joint box
        (OMPL's default; 3.1 rad on the +-pi UR5). Default 0.5 rad, measured on the
        MotionBenchMaker UR5 problems (benchmarks/results/planning.md): long edges are mostly
        blocked in clutter and cost up to 100 state checks each. On the cage scene range 2.5 solved
        11 and 1.5 solved 13 of the first 16 valid problems in 2 s; 0.75 solved 98 and 0.5 all 100
        of the 100 within 1 s (the easy scenes pay ~1.5x on their median for it).
    max_iterations : int
        Iteration budget (one sample per iteration).
    max_nodes : int
        Capacity of each tree.
    first_chunk : int
        Samples of the first kernel call; later calls double up to ``max_chunk`` (the time limit is
        checked between calls).
    """

    range: float | None = 0.5
    max_iterations: int = 1_000_000
    max_nodes: int = 200_000
    first_chunk: int = 64
    max_chunk: int = 8192


@dataclass(frozen=True)
class RRTStats:
    """What a run cost: iterations, tree sizes, wall time (s), and why it stopped."""

    iterations: int
    nodes_start: int
    nodes_goal: int
    time: float
    reason: str  # "connected", "time limit", "iteration limit", "tree full"


def extract_path(nodes0, parent0, nodes1, parent1, i0, i1) -> tuple[np.ndarray, int]:
    """The path from the start root to node ``i0`` of tree 0, then from ``i1`` of tree 1 to its root.

    Returns the waypoints (M, n) and the index of the goal root reached in tree 1.
    """
    a = []
    i = i0
    while i >= 0:
        a.append(nodes0[i])
        i = parent0[i]
    b = []
    i = i1
    root = i1
    while i >= 0:
        b.append(nodes1[i])
        root = i
        i = parent1[i]
    path = np.asarray(a[::-1] + b)
    # the meeting node is in both trees (tree 1 reached it exactly): drop the duplicate
    keep = np.ones(len(path), dtype=bool)
    keep[1:] = np.any(path[1:] != path[:-1], axis=1)
    return np.ascontiguousarray(path[keep]), int(root)


def _kd_arrays(cap, n):
    """Buffers of an incremental k-d tree of ``cap`` nodes (see ``_collision_kernels.kd_insert``)."""
    return (np.empty((cap, n)), np.empty(cap, dtype=np.int64), np.empty(cap, dtype=np.int64), np.empty(cap, dtype=np.int64),
            np.empty(cap + 1, dtype=np.int64), np.empty(cap + 1))


def nearest_reference(nodes, q, wraps) -> tuple[int, float]:
    """Plain numpy twin of the kernels' nearest-node queries: (index of the first nearest row of
    ``nodes`` (N, n) to ``q`` (n,), distance), wrapped on circular joints."""
    d = np.asarray(q, dtype=np.float64) - np.asarray(nodes, dtype=np.float64)
    d = np.where(wraps, (d + np.pi) % (2.0 * np.pi) - np.pi, d)
    d2 = (d * d).sum(axis=1)
    i = int(np.argmin(d2))
    return i, float(np.sqrt(d2[i]))


def rrt_connect(checker, q_start, goals, seed=0, time_limit: float = 1.0, params: RRTParams = RRTParams()):
    """Plan a joint-space path from ``q_start`` to any of ``goals`` with RRT-Connect.

    Parameters
    ----------
    checker : SphereChecker
        Validity of states and segments (the fast path); start and goals must be valid in it.
    q_start : ndarray, shape (n,), rad
    goals : ndarray, shape (k, n) or (n,), rad
    seed : int or numpy.random.Generator
    time_limit : float, s
    params : RRTParams

    Returns
    -------
    path : ndarray, shape (M, n), or None when no path was found
        Starts at ``q_start`` and ends exactly at one of the goals.
    stats : RRTStats

    Examples
    --------
    >>> import numpy as np
    >>> from robokit.models import load_urdf, ur10e_urdf_path
    >>> from robokit.planning import Scene
    >>> robot = load_urdf(ur10e_urdf_path())  # the UR10e + Robotiq 2F-85 shipped with robokit
    >>> scene = Scene()
    >>> scene.add_box("post", (0.1, 0.1, 0.8), np.array([[1, 0, 0, 0.7], [0, 1, 0, 0.17], [0, 0, 1, 0.4], [0, 0, 0, 1.0]]))
    >>> q0 = np.array([2.1, -1.57, 1.57, -1.57, -1.57, 0.0])  # the straight line to q1 hits the post
    >>> q1 = np.array([4.1, -1.57, 1.57, -1.57, -1.57, 0.0])
    >>> from robokit.planning import SphereChecker
    >>> path, stats = rrt_connect(SphereChecker(robot, scene), q0, q1, seed=0)
    >>> stats.reason, bool(np.all(path[0] == q0) and np.all(path[-1] == q1))
    ('connected', True)
    """
    n = checker.model.n_joints
    q_start = check_array("q_start", q_start, (n,))
    goals = check_array("goals", goals, None)
    if goals.ndim == 1:
        goals = goals[None]
    if goals.ndim != 2 or goals.shape[1] != n or goals.shape[0] == 0:
        raise InputError(f"goals: expected shape (n,) or (k, n) with n = {n} and k >= 1, got {goals.shape}")
    rng = as_generator(seed)
    space: JointSpace = checker.space
    step = params.range if params.range is not None else 0.2 * space.extent
    cap = int(params.max_nodes)
    # np.empty only: the pages of the (large) buffers are touched as the trees grow
    nodes0 = np.empty((cap, n))
    nodes1 = np.empty((cap, n))
    parent0 = np.empty(cap, dtype=np.int64)
    parent1 = np.empty(cap, dtype=np.int64)
    nodes0[0] = q_start
    nodes1[: len(goals)] = goals
    parent0[0] = -1
    parent1[: len(goals)] = -1
    kd0, kd1 = _kd_arrays(cap, n), _kd_arrays(cap, n)
    wraps = np.ascontiguousarray(space.wraps)
    K.kd_build(kd0, nodes0, 1, wraps)
    K.kd_build(kd1, nodes1, len(goals), wraps)
    state = np.array([1, len(goals), 0, 0, -1, -1], dtype=np.int64)
    q_new = np.empty(n)
    checker._sync()
    rob, env, work = checker._robot, checker._env, checker._work
    if not K.rrt_connect.signatures:  # compile (or load from the cache) outside the time budget
        K.rrt_connect(nodes0, parent0, kd0, nodes1, parent1, kd1, state.copy(), np.empty((0, n)), step, rob, env, checker.pad, work,
                      checker.joint_resolution, checker.point_resolution, q_new)
        K.motion_free(q_start, q_start, rob, env, checker.pad, work, checker.joint_resolution, checker.point_resolution)
    t0 = time.perf_counter()
    # a goal reachable straight from the start: RRT-Connect's first connect would find it too,
    # but only after one sample; test the direct segments first
    for g in range(len(goals)):
        if K.motion_free(q_start, goals[g], rob, env, checker.pad, work, checker.joint_resolution, checker.point_resolution):
            stats = RRTStats(0, 1, len(goals), time.perf_counter() - t0, "connected")
            return np.ascontiguousarray(np.stack([q_start, goals[g]])), stats
    chunk = int(params.first_chunk)
    reason = "iteration limit"
    while state[3] < params.max_iterations:
        if time.perf_counter() - t0 > time_limit:
            reason = "time limit"
            break
        m = int(min(chunk, params.max_iterations - state[3]))
        samples = space.sample(rng, m)
        code = K.rrt_connect(nodes0, parent0, kd0, nodes1, parent1, kd1, state, samples, step, rob, env, checker.pad, work,
                             checker.joint_resolution, checker.point_resolution, q_new)
        if code == 1:
            path, _ = extract_path(nodes0, parent0, nodes1, parent1, int(state[4]), int(state[5]))
            stats = RRTStats(int(state[3]), int(state[0]), int(state[1]), time.perf_counter() - t0, "connected")
            return path, stats
        if code == -1:
            reason = "tree full"
            break
        # double the chunk, but not past what fits in the remaining time at the measured rate
        elapsed = time.perf_counter() - t0
        per_iteration = elapsed / max(int(state[3]), 1)
        fits = int((time_limit - elapsed) / per_iteration) + 1 if per_iteration > 0.0 else int(params.max_chunk)
        chunk = max(1, min(2 * chunk, int(params.max_chunk), fits))
    stats = RRTStats(int(state[3]), int(state[0]), int(state[1]), time.perf_counter() - t0, reason)
    return None, stats
