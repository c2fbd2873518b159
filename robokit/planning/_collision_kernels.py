"""numba kernels of the sphere collision checker and of RRT-Connect (see spheres.py and rrt.py).

The data is passed as two tuples of arrays built by :class:`robokit.planning.spheres.SphereChecker`:

``robot`` = (R_fixed (n+1, 3, 3), p_fixed (n+1, 3), axes (n, 3), prismatic (n,) bool,
             sph (S, 4) centre in its chain frame + radius, sph_frame (S,) int64,
             grp (G, 4) bounding sphere of each group (link) in its frame, grp_frame (G,) int64,
             grp_start (G + 1,) int64 sphere ranges, self_pairs (P, 2) int64 group pairs,
             wraps (n,) bool, lever (n,) m (largest distance of any sphere point from joint i),
             tables (P, G, G) bool: link pairs decided by a joint-space table instead of spheres,
             blocked cells True; tmeta (P, 6): joint index j1, j2 (-1: unused), lo1, step1, lo2, step2,
             fsph (n+1, 4) bounding sphere of everything on each chain frame, in that frame,
             fgroups (G,) group indices sorted by frame, fg_start (n+2,) their ranges per frame)
``env``   = (boxes (B, 15): centre, R row-major, half extents; spheres (K, 4): centre, radius;
             cylinders (C, 8): centre, unit axis, radius, half length;
             capsules (D, 7): end point a, end point b, radius;
             cballs (E, n + 1): forbidden balls in joint space, centre (n,) and radius (rad),
             placed by the planner around states the exact check rejected)
``work``  = (R (n+1, 3, 3), p (n+1, 3), centres (S, 3), group centres (G, 3), q (n,), q (n,),
             placed (G,) bool: which groups' sphere centres are up to date)

Small helpers are inlined (``inline="always"``): a call that passes arrays costs reference
counting on every argument, which dominated the check before.

The chain frames follow ``joint_frames()``: frame 0 = ``T_fixed[0]``, frame k =
``T_fixed[0] M_1 T_fixed[1] ... T_fixed[k-1] M_k`` (k = 1..n). Every kernel has a plain numpy twin
in :mod:`robokit.planning.spheres` (``_config_free_reference``) that the tests compare with.
"""

from __future__ import annotations

import numpy as np

from robokit._jit import jit

# --------------------------------------------------------------------------------------------
# forward kinematics of the chain frames
# --------------------------------------------------------------------------------------------


@jit(inline="always")
def chain_frames(R_fixed, p_fixed, axes, prismatic, q, R, p):
    """Fill R (n+1, 3, 3), p (n+1, 3) with the chain frames at q (see module docstring)."""
    n = q.shape[0]
    for i in range(3):
        p[0, i] = p_fixed[0, i]
        for j in range(3):
            R[0, i, j] = R_fixed[0, i, j]
    for k in range(1, n + 1):
        # parent frame: frame k-1, then the fixed transform T_fixed[k-1] (k >= 2)
        if k >= 2:
            for i in range(3):
                acc = p[k - 1, i]
                for j in range(3):
                    acc += R[k - 1, i, j] * p_fixed[k - 1, j]
                p[k, i] = acc
            for i in range(3):
                for j in range(3):
                    acc = 0.0
                    for m in range(3):
                        acc += R[k - 1, i, m] * R_fixed[k - 1, m, j]
                    R[k, i, j] = acc
        else:
            for i in range(3):
                p[1, i] = p[0, i]
                for j in range(3):
                    R[1, i, j] = R[0, i, j]
        # joint motion M_k about / along the local axis
        ax0 = axes[k - 1, 0]
        ax1 = axes[k - 1, 1]
        ax2 = axes[k - 1, 2]
        if prismatic[k - 1]:
            d = q[k - 1]
            for i in range(3):
                p[k, i] += d * (R[k, i, 0] * ax0 + R[k, i, 1] * ax1 + R[k, i, 2] * ax2)
        else:
            c = np.cos(q[k - 1])
            s = np.sin(q[k - 1])
            v = 1.0 - c
            m00 = c + ax0 * ax0 * v
            m01 = ax0 * ax1 * v - ax2 * s
            m02 = ax0 * ax2 * v + ax1 * s
            m10 = ax1 * ax0 * v + ax2 * s
            m11 = c + ax1 * ax1 * v
            m12 = ax1 * ax2 * v - ax0 * s
            m20 = ax2 * ax0 * v - ax1 * s
            m21 = ax2 * ax1 * v + ax0 * s
            m22 = c + ax2 * ax2 * v
            for i in range(3):
                r0 = R[k, i, 0]
                r1 = R[k, i, 1]
                r2 = R[k, i, 2]
                R[k, i, 0] = r0 * m00 + r1 * m10 + r2 * m20
                R[k, i, 1] = r0 * m01 + r1 * m11 + r2 * m21
                R[k, i, 2] = r0 * m02 + r1 * m12 + r2 * m22


# --------------------------------------------------------------------------------------------
# sphere versus primitive tests (squared distances, no sqrt on the fast path)
# --------------------------------------------------------------------------------------------


@jit(inline="always")
def sphere_hits_box(cx, cy, cz, r, boxes, k):
    dx = cx - boxes[k, 0]
    dy = cy - boxes[k, 1]
    dz = cz - boxes[k, 2]
    d2 = 0.0
    for a in range(3):
        # local coordinate along box axis a: column a of R = row-major entries a, 3 + a, 6 + a
        u = boxes[k, 3 + a] * dx + boxes[k, 6 + a] * dy + boxes[k, 9 + a] * dz
        h = boxes[k, 12 + a]
        if u > h:
            d2 += (u - h) * (u - h)
        elif u < -h:
            d2 += (u + h) * (u + h)
        if d2 > r * r:
            return False
    return True


@jit(inline="always")
def sphere_hits_sphere(cx, cy, cz, r, spheres, k):
    dx = cx - spheres[k, 0]
    dy = cy - spheres[k, 1]
    dz = cz - spheres[k, 2]
    rr = r + spheres[k, 3]
    return dx * dx + dy * dy + dz * dz <= rr * rr


@jit(inline="always")
def sphere_hits_cylinder(cx, cy, cz, r, cylinders, k):
    dx = cx - cylinders[k, 0]
    dy = cy - cylinders[k, 1]
    dz = cz - cylinders[k, 2]
    z = dx * cylinders[k, 3] + dy * cylinders[k, 4] + dz * cylinders[k, 5]
    rx = dx - z * cylinders[k, 3]
    ry = dy - z * cylinders[k, 4]
    rz = dz - z * cylinders[k, 5]
    rho = np.sqrt(rx * rx + ry * ry + rz * rz)
    dr = rho - cylinders[k, 6]
    if dr < 0.0:
        dr = 0.0
    dzz = abs(z) - cylinders[k, 7]
    if dzz < 0.0:
        dzz = 0.0
    return dr * dr + dzz * dzz <= r * r


@jit(inline="always")
def sphere_hits_capsule(cx, cy, cz, r, capsules, k):
    ux = capsules[k, 3] - capsules[k, 0]
    uy = capsules[k, 4] - capsules[k, 1]
    uz = capsules[k, 5] - capsules[k, 2]
    wx = cx - capsules[k, 0]
    wy = cy - capsules[k, 1]
    wz = cz - capsules[k, 2]
    uu = ux * ux + uy * uy + uz * uz
    t = 0.0
    if uu > 0.0:
        t = (wx * ux + wy * uy + wz * uz) / uu
        if t < 0.0:
            t = 0.0
        elif t > 1.0:
            t = 1.0
    ex = wx - t * ux
    ey = wy - t * uy
    ez = wz - t * uz
    rr = r + capsules[k, 6]
    return ex * ex + ey * ey + ez * ez <= rr * rr


@jit(inline="always")
def sphere_hits_env(cx, cy, cz, r, boxes, spheres, cylinders, capsules):
    for i in range(boxes.shape[0]):
        if sphere_hits_box(cx, cy, cz, r, boxes, i):
            return True
    for i in range(spheres.shape[0]):
        if sphere_hits_sphere(cx, cy, cz, r, spheres, i):
            return True
    for i in range(cylinders.shape[0]):
        if sphere_hits_cylinder(cx, cy, cz, r, cylinders, i):
            return True
    for i in range(capsules.shape[0]):
        if sphere_hits_capsule(cx, cy, cz, r, capsules, i):
            return True
    return False


@jit(inline="always")
def _sphere_hits_obstacle(cx, cy, cz, r, kind, i, boxes, spheres, cylinders, capsules):
    if kind == 0:
        return sphere_hits_box(cx, cy, cz, r, boxes, i)
    if kind == 1:
        return sphere_hits_sphere(cx, cy, cz, r, spheres, i)
    if kind == 2:
        return sphere_hits_cylinder(cx, cy, cz, r, cylinders, i)
    return sphere_hits_capsule(cx, cy, cz, r, capsules, i)


# --------------------------------------------------------------------------------------------
# one configuration, one segment
# --------------------------------------------------------------------------------------------


@jit(inline="always")
def table_blocked(q, tables, tmeta, t):
    """Whether table t marks the cell of q blocked (nearest grid node of its one or two joints)."""
    G = tables.shape[1]
    j1 = int(tmeta[t, 0])
    i1 = int(np.floor((q[j1] - tmeta[t, 2]) / tmeta[t, 3] + 0.5))
    i1 = min(max(i1, 0), G - 1)
    i2 = 0
    j2 = int(tmeta[t, 1])
    if j2 >= 0:
        i2 = int(np.floor((q[j2] - tmeta[t, 4]) / tmeta[t, 5] + 0.5))
        i2 = min(max(i2, 0), G - 1)
    return tables[t, i1, i2]


@jit(inline="always")
def _place_group(g, grp_start, sph, sph_frame, R, p, cen):
    for s in range(grp_start[g], grp_start[g + 1]):
        f = sph_frame[s]
        for i in range(3):
            cen[s, i] = p[f, i] + R[f, i, 0] * sph[s, 0] + R[f, i, 1] * sph[s, 1] + R[f, i, 2] * sph[s, 2]


@jit
def config_free(q, robot, env, pad, work):
    """True when no padded sphere touches the environment and no self pair of groups overlaps.

    Three levels of spheres, coarse to fine, each tested only where the level above touches: one
    bounding sphere per chain frame (everything that rides on it), one per group (link), then the
    link's spheres; a group's spheres are placed in the world only when a test needs them.
    """
    (R_fixed, p_fixed, axes, prismatic, sph, sph_frame, grp, grp_frame, grp_start, self_pairs, wraps, lever, tables, tmeta,
     fsph, fgroups, fg_start) = robot
    boxes, spheres, cylinders, capsules, cballs = env
    R, p, cen, gcen, qa, qb, placed = work
    for t in range(tables.shape[0]):
        if table_blocked(q, tables, tmeta, t):
            return False
    for e in range(cballs.shape[0]):
        d2 = 0.0
        for j in range(q.shape[0]):
            d = q[j] - cballs[e, j]
            if wraps[j]:
                d = (d + np.pi) % (2.0 * np.pi) - np.pi
            d2 += d * d
        if d2 <= cballs[e, -1] * cballs[e, -1]:
            return False
    chain_frames(R_fixed, p_fixed, axes, prismatic, q, R, p)
    n_groups = grp.shape[0]
    # group bounding spheres in the world
    for g in range(n_groups):
        f = grp_frame[g]
        for i in range(3):
            gcen[g, i] = p[f, i] + R[f, i, 0] * grp[g, 0] + R[f, i, 1] * grp[g, 1] + R[f, i, 2] * grp[g, 2]
        placed[g] = False
    # robot against the world: frame sphere, then group sphere, then the group's spheres, per obstacle.
    # One block per obstacle kind on purpose: one loop over the kinds through _sphere_hits_obstacle
    # gives the same answers but made 1000 UR5 state checks 2.2x slower (2.97 vs 1.35 ms, 19:15 UTC)
    for f in range(fsph.shape[0]):
        if fg_start[f] == fg_start[f + 1]:
            continue
        fx = p[f, 0] + R[f, 0, 0] * fsph[f, 0] + R[f, 0, 1] * fsph[f, 1] + R[f, 0, 2] * fsph[f, 2]
        fy = p[f, 1] + R[f, 1, 0] * fsph[f, 0] + R[f, 1, 1] * fsph[f, 1] + R[f, 1, 2] * fsph[f, 2]
        fz = p[f, 2] + R[f, 2, 0] * fsph[f, 0] + R[f, 2, 1] * fsph[f, 1] + R[f, 2, 2] * fsph[f, 2]
        fr = fsph[f, 3] + pad
        for o in range(boxes.shape[0]):
            if sphere_hits_box(fx, fy, fz, fr, boxes, o):
                for m in range(fg_start[f], fg_start[f + 1]):
                    g = fgroups[m]
                    if sphere_hits_box(gcen[g, 0], gcen[g, 1], gcen[g, 2], grp[g, 3] + pad, boxes, o):
                        if not placed[g]:
                            _place_group(g, grp_start, sph, sph_frame, R, p, cen)
                            placed[g] = True
                        for s in range(grp_start[g], grp_start[g + 1]):
                            if sphere_hits_box(cen[s, 0], cen[s, 1], cen[s, 2], sph[s, 3] + pad, boxes, o):
                                return False
        for o in range(spheres.shape[0]):
            if sphere_hits_sphere(fx, fy, fz, fr, spheres, o):
                for m in range(fg_start[f], fg_start[f + 1]):
                    g = fgroups[m]
                    if sphere_hits_sphere(gcen[g, 0], gcen[g, 1], gcen[g, 2], grp[g, 3] + pad, spheres, o):
                        if not placed[g]:
                            _place_group(g, grp_start, sph, sph_frame, R, p, cen)
                            placed[g] = True
                        for s in range(grp_start[g], grp_start[g + 1]):
                            if sphere_hits_sphere(cen[s, 0], cen[s, 1], cen[s, 2], sph[s, 3] + pad, spheres, o):
                                return False
        for o in range(cylinders.shape[0]):
            if sphere_hits_cylinder(fx, fy, fz, fr, cylinders, o):
                for m in range(fg_start[f], fg_start[f + 1]):
                    g = fgroups[m]
                    if sphere_hits_cylinder(gcen[g, 0], gcen[g, 1], gcen[g, 2], grp[g, 3] + pad, cylinders, o):
                        if not placed[g]:
                            _place_group(g, grp_start, sph, sph_frame, R, p, cen)
                            placed[g] = True
                        for s in range(grp_start[g], grp_start[g + 1]):
                            if sphere_hits_cylinder(cen[s, 0], cen[s, 1], cen[s, 2], sph[s, 3] + pad, cylinders, o):
                                return False
        for o in range(capsules.shape[0]):
            if sphere_hits_capsule(fx, fy, fz, fr, capsules, o):
                for m in range(fg_start[f], fg_start[f + 1]):
                    g = fgroups[m]
                    if sphere_hits_capsule(gcen[g, 0], gcen[g, 1], gcen[g, 2], grp[g, 3] + pad, capsules, o):
                        if not placed[g]:
                            _place_group(g, grp_start, sph, sph_frame, R, p, cen)
                            placed[g] = True
                        for s in range(grp_start[g], grp_start[g + 1]):
                            if sphere_hits_capsule(cen[s, 0], cen[s, 1], cen[s, 2], sph[s, 3] + pad, capsules, o):
                                return False
    # self collision over the enabled group pairs
    for k in range(self_pairs.shape[0]):
        ga = self_pairs[k, 0]
        gb = self_pairs[k, 1]
        dx = gcen[ga, 0] - gcen[gb, 0]
        dy = gcen[ga, 1] - gcen[gb, 1]
        dz = gcen[ga, 2] - gcen[gb, 2]
        rr = grp[ga, 3] + grp[gb, 3] + 2.0 * pad
        if dx * dx + dy * dy + dz * dz > rr * rr:
            continue
        if not placed[ga]:
            _place_group(ga, grp_start, sph, sph_frame, R, p, cen)
            placed[ga] = True
        if not placed[gb]:
            _place_group(gb, grp_start, sph, sph_frame, R, p, cen)
            placed[gb] = True
        for sa in range(grp_start[ga], grp_start[ga + 1]):
            for sb in range(grp_start[gb], grp_start[gb + 1]):
                dx = cen[sa, 0] - cen[sb, 0]
                dy = cen[sa, 1] - cen[sb, 1]
                dz = cen[sa, 2] - cen[sb, 2]
                rr = sph[sa, 3] + sph[sb, 3] + 2.0 * pad
                if dx * dx + dy * dy + dz * dz <= rr * rr:
                    return False
    return True


@jit
def configs_free(Q, robot, env, pad, work, out):
    """out[i] = config_free(Q[i]) for every row of Q (N, n)."""
    for i in range(Q.shape[0]):
        out[i] = config_free(Q[i], robot, env, pad, work)


@jit(inline="always")
def segment_steps(qa, qb, wraps, lever, joint_res, point_res):
    """Number of equal steps so that each moves <= joint_res (rad, Euclidean) and every sphere
    point <= point_res (m, via the lever bound); point_res <= 0 switches the second bound off."""
    d2 = 0.0
    disp = 0.0
    for j in range(qa.shape[0]):
        d = qb[j] - qa[j]
        if wraps[j]:
            d = (d + np.pi) % (2.0 * np.pi) - np.pi
        d2 += d * d
        disp += abs(d) * lever[j]
    k = int(np.ceil(np.sqrt(d2) / joint_res))
    if point_res > 0.0:
        k2 = int(np.ceil(disp / point_res))
        if k2 > k:
            k = k2
    if k < 1:
        k = 1
    return k


@jit(inline="always")
def _interp_into(qa, qb, t, wraps, out):
    for j in range(qa.shape[0]):
        d = qb[j] - qa[j]
        if wraps[j]:
            d = (d + np.pi) % (2.0 * np.pi) - np.pi
            v = qa[j] + t * d
            out[j] = (v + np.pi) % (2.0 * np.pi) - np.pi
        else:
            out[j] = qa[j] + t * d


@jit
def motion_free(qa, qb, robot, env, pad, work, joint_res, point_res):
    """Whether the straight segment qa -> qb is free, qa assumed free.

    The states s/k, s = 1..k, are visited coarse to fine (qb first, then the odd multiples of
    the largest power of two, ...), so a blocked segment is usually found after a few checks.
    """
    wraps = robot[10]
    lever = robot[11]
    qs = work[5]
    k = segment_steps(qa, qb, wraps, lever, joint_res, point_res)
    if not config_free(qb, robot, env, pad, work):
        return False
    stride = 1
    while stride * 2 <= k:
        stride *= 2
    while stride >= 1:
        i = stride
        while i < k:
            _interp_into(qa, qb, i / k, wraps, qs)
            if not config_free(qs, robot, env, pad, work):
                return False
            i += 2 * stride
        stride //= 2
    return True


# --------------------------------------------------------------------------------------------
# RRT-Connect
# --------------------------------------------------------------------------------------------

ADVANCED = 0
REACHED = 1
TRAPPED = 2


@jit(inline="always")
def _dist2(q, node, wraps, bound):
    """Squared joint-space distance (wrapped on circular joints); stops early once >= bound."""
    d2 = 0.0
    for j in range(q.shape[0]):
        d = q[j] - node[j]
        if wraps[j]:
            d = (d + np.pi) % (2.0 * np.pi) - np.pi
        d2 += d * d
        if d2 >= bound:
            break
    return d2


@jit(inline="always")
def nearest_linear(nodes, count, q, wraps):
    """Index of the nearest of the first ``count`` nodes (linear scan; the k-d tree's reference)."""
    best = -1
    best_d = np.inf
    for i in range(count):
        d2 = _dist2(q, nodes[i], wraps, best_d)
        if d2 < best_d:
            best_d = d2
            best = i
    return best, np.sqrt(best_d)


# --------------------------------------------------------------------------------------------
# incremental k-d tree over a tree's nodes (Bentley 1975; Friedman, Bentley, Finkel 1977)
#
# ``kd`` = (key (cap, n): the node wrapped into [-pi, pi) on circular joints, left (cap,), right
# (cap,) child indices (-1: none), sdim (cap,) split dimension, stack (cap + 1,) int64 and
# bounds (cap + 1,) float: the query's work stack). Node 0 is the root; node i is inserted by
# walking down from the root (left when key[i, d] < key[c, d]) and hangs below the leaf it
# reaches, splitting on the next dimension. No rebalancing: RRT samples are uniform, so the
# depth stays near log2(count); a CONNECT run (points on a line) adds a short chain.
# --------------------------------------------------------------------------------------------


@jit(inline="always")
def kd_insert(kd, nodes, i, wraps):
    """Insert node i (its row of ``nodes``) into the k-d tree ``kd``; node 0 must be inserted first."""
    key, left, right, sdim, _, _ = kd
    n = nodes.shape[1]
    for j in range(n):
        v = nodes[i, j]
        if wraps[j]:
            v = (v + np.pi) % (2.0 * np.pi) - np.pi
        key[i, j] = v
    left[i] = -1
    right[i] = -1
    if i == 0:
        sdim[0] = 0
        return
    c = 0
    while True:
        d = sdim[c]
        if key[i, d] < key[c, d]:
            if left[c] < 0:
                left[c] = i
                break
            c = left[c]
        else:
            if right[c] < 0:
                right[c] = i
                break
            c = right[c]
    sdim[i] = (sdim[c] + 1) % n


@jit(inline="always")
def _plane_bound(qd, s, wrap):
    """Lower bound on the distance along one dimension from qd to the half-space of the split s
    that does not hold qd: |qd - s|, or on a circle the nearer end of the arc [s, pi) / [-pi, s)."""
    if not wrap:
        return abs(qd - s)
    d = abs((qd - s + np.pi) % (2.0 * np.pi) - np.pi)
    # the other end of the far arc is +-pi, as far from qd as pi - |qd|
    e = np.pi - abs(qd)
    return d if d < e else e


@jit(inline="always")
def kd_nearest(kd, nodes, q, wraps):
    """Index of the node nearest to q (exact: the same node distance as :func:`nearest_linear`)."""
    key, left, right, sdim, stack, bounds = kd
    best = -1
    best_d = np.inf
    stack[0] = 0
    bounds[0] = 0.0
    sp = 1
    while sp > 0:
        sp -= 1
        c = stack[sp]
        b = bounds[sp]
        while c >= 0 and b < best_d:
            d2 = _dist2(q, nodes[c], wraps, best_d)
            if d2 < best_d:
                best_d = d2
                best = c
            d = sdim[c]
            qd = q[d]
            if wraps[d]:
                qd = (qd + np.pi) % (2.0 * np.pi) - np.pi
            if qd < key[c, d]:
                near = left[c]
                far = right[c]
            else:
                near = right[c]
                far = left[c]
            if far >= 0:
                pb = _plane_bound(qd, key[c, d], wraps[d])
                pb = pb * pb
                if pb > b:
                    fb = pb
                else:
                    fb = b
                if fb < best_d:
                    stack[sp] = far
                    bounds[sp] = fb
                    sp += 1
            c = near
    return best, np.sqrt(best_d)


@jit
def kd_build(kd, nodes, count, wraps):
    """Insert nodes 0..count-1 (a fresh tree)."""
    for i in range(count):
        kd_insert(kd, nodes, i, wraps)


@jit
def kd_query(kd, nodes, q, wraps):
    """:func:`kd_nearest` callable from Python (for the tests): (index, distance)."""
    return kd_nearest(kd, nodes, q, wraps)


@jit
def linear_query(nodes, count, q, wraps):
    """:func:`nearest_linear` callable from Python (for the tests): (index, distance)."""
    return nearest_linear(nodes, count, q, wraps)


@jit
def _extend(nodes, parent, kd, count, q_target, step, robot, env, pad, work, joint_res, point_res, q_new):
    """One RRT extension toward q_target; returns (status, new count)."""
    wraps = robot[10]
    if count >= nodes.shape[0]:
        return TRAPPED, count
    i_near, d = kd_nearest(kd, nodes, q_target, wraps)
    q_near = nodes[i_near]
    if d <= step:
        for j in range(q_new.shape[0]):
            q_new[j] = q_target[j]
        status = REACHED
    else:
        _interp_into(q_near, q_target, step / d, wraps, q_new)
        status = ADVANCED
    if not motion_free(q_near, q_new, robot, env, pad, work, joint_res, point_res):
        return TRAPPED, count
    nodes[count, :] = q_new
    parent[count] = i_near
    kd_insert(kd, nodes, count, wraps)
    return status, count + 1


@jit
def rrt_connect(nodes0, parent0, kd0, nodes1, parent1, kd1, state, samples, step, robot, env, pad, work, joint_res, point_res, q_new):
    """Run RRT-Connect iterations, one per row of ``samples``, until the trees connect.

    ``state`` (int64, 6): [count0, count1, active tree (0 or 1), iterations, node of tree 0,
    node of tree 1]; the last two are set when the trees meet, -1 before. Tree 0 grows from the
    start, tree 1 from every goal. Returns 1 when connected, 0 when the samples ran out, -1 when a
    tree is full. ``kd0``, ``kd1``: the k-d trees of the two trees' nodes (:func:`kd_build` of
    the roots before the first call).
    """
    for it in range(samples.shape[0]):
        state[3] += 1
        q_rand = samples[it]
        if state[2] == 0:
            na, pa, ka, nb, pb, kb = nodes0, parent0, kd0, nodes1, parent1, kd1
            ca, cb = state[0], state[1]
        else:
            na, pa, ka, nb, pb, kb = nodes1, parent1, kd1, nodes0, parent0, kd0
            ca, cb = state[1], state[0]
        if ca >= na.shape[0] or cb >= nb.shape[0]:
            return -1
        status, ca = _extend(na, pa, ka, ca, q_rand, step, robot, env, pad, work, joint_res, point_res, q_new)
        connected = False
        if status != TRAPPED:
            q_target = na[ca - 1]
            # CONNECT: extend tree b toward the new node until it is reached or blocked
            while True:
                status_b, cb = _extend(nb, pb, kb, cb, q_target, step, robot, env, pad, work, joint_res, point_res, q_new)
                if status_b != ADVANCED:
                    break
            connected = status_b == REACHED
        if state[2] == 0:
            state[0], state[1] = ca, cb
        else:
            state[1], state[0] = ca, cb
        if connected:
            if state[2] == 0:
                state[4], state[5] = ca - 1, cb - 1
            else:
                state[4], state[5] = cb - 1, ca - 1
            return 1
        state[2] = 1 - state[2]
    return 0


# --------------------------------------------------------------------------------------------
# which (group, obstacle) and (group, group) pairs the spheres cannot clear (the exact checker's
# broad phase: a pair not listed here is free, because the spheres enclose the shapes)
# --------------------------------------------------------------------------------------------


@jit
def config_hits(q, robot, env, pad, work, hits):
    """Fill hits (H, 3) with (0, group, obstacle) and (1, group a, group b) rows whose spheres touch.

    Obstacles are numbered boxes first, then spheres, cylinders, capsules. Returns the number of
    rows (at most H; -1 when more would be needed).
    """
    (R_fixed, p_fixed, axes, prismatic, sph, sph_frame, grp, grp_frame, grp_start, self_pairs, wraps, lever, tables, tmeta,
     fsph, fgroups, fg_start) = robot
    boxes, spheres, cylinders, capsules, cballs = env
    R, p, cen, gcen, qa, qb, placed = work
    chain_frames(R_fixed, p_fixed, axes, prismatic, q, R, p)
    n_groups = grp.shape[0]
    for g in range(n_groups):
        f = grp_frame[g]
        for i in range(3):
            gcen[g, i] = p[f, i] + R[f, i, 0] * grp[g, 0] + R[f, i, 1] * grp[g, 1] + R[f, i, 2] * grp[g, 2]
    for s in range(sph.shape[0]):
        f = sph_frame[s]
        for i in range(3):
            cen[s, i] = p[f, i] + R[f, i, 0] * sph[s, 0] + R[f, i, 1] * sph[s, 1] + R[f, i, 2] * sph[s, 2]
    count = 0
    H = hits.shape[0]
    counts = (boxes.shape[0], spheres.shape[0], cylinders.shape[0], capsules.shape[0])
    for g in range(n_groups):
        offset = 0
        for kind in range(4):
            for i in range(counts[kind]):
                if _sphere_hits_obstacle(gcen[g, 0], gcen[g, 1], gcen[g, 2], grp[g, 3] + pad, kind, i, boxes, spheres, cylinders, capsules):
                    for s in range(grp_start[g], grp_start[g + 1]):
                        if _sphere_hits_obstacle(cen[s, 0], cen[s, 1], cen[s, 2], sph[s, 3] + pad, kind, i, boxes, spheres, cylinders, capsules):
                            if count >= H:
                                return -1
                            hits[count, 0] = 0
                            hits[count, 1] = g
                            hits[count, 2] = offset + i
                            count += 1
                            break
            offset += counts[kind]
    for k in range(self_pairs.shape[0]):
        ga = self_pairs[k, 0]
        gb = self_pairs[k, 1]
        dx = gcen[ga, 0] - gcen[gb, 0]
        dy = gcen[ga, 1] - gcen[gb, 1]
        dz = gcen[ga, 2] - gcen[gb, 2]
        rr = grp[ga, 3] + grp[gb, 3] + 2.0 * pad
        if dx * dx + dy * dy + dz * dz > rr * rr:
            continue
        touching = False
        for sa in range(grp_start[ga], grp_start[ga + 1]):
            for sb in range(grp_start[gb], grp_start[gb + 1]):
                dx = cen[sa, 0] - cen[sb, 0]
                dy = cen[sa, 1] - cen[sb, 1]
                dz = cen[sa, 2] - cen[sb, 2]
                rr = sph[sa, 3] + sph[sb, 3] + 2.0 * pad
                if dx * dx + dy * dy + dz * dz <= rr * rr:
                    touching = True
                    break
            if touching:
                break
        if touching:
            if count >= H:
                return -1
            hits[count, 0] = 1
            hits[count, 1] = ga
            hits[count, 2] = gb
            count += 1
    return count


@jit
def configs_touch(Q, robot, env, pad, work, pairs, touch):
    """The broad phase of the exact check, over many states at once.

    ``touch`` (N, G * E + P) bool: ``touch[i, g * E + o]`` = the spheres of group g (padded by
    ``pad``) touch obstacle o at Q[i] (obstacles numbered boxes, spheres, cylinders, capsules);
    ``touch[i, G * E + k]`` = the spheres of the groups of ``pairs[k]`` (P, 2) overlap. A pair left
    False cannot collide (the spheres enclose the shapes). Tables and forbidden balls are ignored.
    """
    (R_fixed, p_fixed, axes, prismatic, sph, sph_frame, grp, grp_frame, grp_start, self_pairs, wraps, lever, tables, tmeta,
     fsph, fgroups, fg_start) = robot
    boxes, spheres, cylinders, capsules, cballs = env
    R, p, cen, gcen, qa, qb, placed = work
    n_groups = grp.shape[0]
    counts = (boxes.shape[0], spheres.shape[0], cylinders.shape[0], capsules.shape[0])
    E = counts[0] + counts[1] + counts[2] + counts[3]
    for row in range(Q.shape[0]):
        chain_frames(R_fixed, p_fixed, axes, prismatic, Q[row], R, p)
        for g in range(n_groups):
            f = grp_frame[g]
            for i in range(3):
                gcen[g, i] = p[f, i] + R[f, i, 0] * grp[g, 0] + R[f, i, 1] * grp[g, 1] + R[f, i, 2] * grp[g, 2]
        for s in range(sph.shape[0]):
            f = sph_frame[s]
            for i in range(3):
                cen[s, i] = p[f, i] + R[f, i, 0] * sph[s, 0] + R[f, i, 1] * sph[s, 1] + R[f, i, 2] * sph[s, 2]
        for g in range(n_groups):
            gx, gy, gz, gr = gcen[g, 0], gcen[g, 1], gcen[g, 2], grp[g, 3] + pad
            s0, s1 = grp_start[g], grp_start[g + 1]
            col = g * E
            for i in range(counts[0]):
                if sphere_hits_box(gx, gy, gz, gr, boxes, i):
                    for s in range(s0, s1):
                        if sphere_hits_box(cen[s, 0], cen[s, 1], cen[s, 2], sph[s, 3] + pad, boxes, i):
                            touch[row, col + i] = True
                            break
            col += counts[0]
            for i in range(counts[1]):
                if sphere_hits_sphere(gx, gy, gz, gr, spheres, i):
                    for s in range(s0, s1):
                        if sphere_hits_sphere(cen[s, 0], cen[s, 1], cen[s, 2], sph[s, 3] + pad, spheres, i):
                            touch[row, col + i] = True
                            break
            col += counts[1]
            for i in range(counts[2]):
                if sphere_hits_cylinder(gx, gy, gz, gr, cylinders, i):
                    for s in range(s0, s1):
                        if sphere_hits_cylinder(cen[s, 0], cen[s, 1], cen[s, 2], sph[s, 3] + pad, cylinders, i):
                            touch[row, col + i] = True
                            break
            col += counts[2]
            for i in range(counts[3]):
                if sphere_hits_capsule(gx, gy, gz, gr, capsules, i):
                    for s in range(s0, s1):
                        if sphere_hits_capsule(cen[s, 0], cen[s, 1], cen[s, 2], sph[s, 3] + pad, capsules, i):
                            touch[row, col + i] = True
                            break
        base = n_groups * E
        for k in range(pairs.shape[0]):
            ga = pairs[k, 0]
            gb = pairs[k, 1]
            dx = gcen[ga, 0] - gcen[gb, 0]
            dy = gcen[ga, 1] - gcen[gb, 1]
            dz = gcen[ga, 2] - gcen[gb, 2]
            rr = grp[ga, 3] + grp[gb, 3] + 2.0 * pad
            if dx * dx + dy * dy + dz * dz > rr * rr:
                continue
            touching = False
            for sa in range(grp_start[ga], grp_start[ga + 1]):
                for sb in range(grp_start[gb], grp_start[gb + 1]):
                    dx = cen[sa, 0] - cen[sb, 0]
                    dy = cen[sa, 1] - cen[sb, 1]
                    dz = cen[sa, 2] - cen[sb, 2]
                    rr = sph[sa, 3] + sph[sb, 3] + 2.0 * pad
                    if dx * dx + dy * dy + dz * dz <= rr * rr:
                        touching = True
                        break
                if touching:
                    break
            touch[row, base + k] = touching


# --------------------------------------------------------------------------------------------
# poses of the exact checker's objects over many states (serial: no thread start per call)
# --------------------------------------------------------------------------------------------


@jit(inline="always")
def _quat_wxyz(m00, m01, m02, m10, m11, m12, m20, m21, m22, out):
    """Unit quaternion (w, x, y, z) of a rotation matrix (Shepperd's method, largest pivot)."""
    tr = m00 + m11 + m22
    if tr > 0.0:
        s = np.sqrt(tr + 1.0) * 2.0
        out[0] = 0.25 * s
        out[1] = (m21 - m12) / s
        out[2] = (m02 - m20) / s
        out[3] = (m10 - m01) / s
    elif m00 > m11 and m00 > m22:
        s = np.sqrt(1.0 + m00 - m11 - m22) * 2.0
        out[0] = (m21 - m12) / s
        out[1] = 0.25 * s
        out[2] = (m01 + m10) / s
        out[3] = (m02 + m20) / s
    elif m11 > m22:
        s = np.sqrt(1.0 + m11 - m00 - m22) * 2.0
        out[0] = (m02 - m20) / s
        out[1] = (m01 + m10) / s
        out[2] = 0.25 * s
        out[3] = (m12 + m21) / s
    else:
        s = np.sqrt(1.0 + m22 - m00 - m11) * 2.0
        out[0] = (m10 - m01) / s
        out[1] = (m02 + m20) / s
        out[2] = (m12 + m21) / s
        out[3] = 0.25 * s


@jit
def object_poses_batch(Q, R_fixed, p_fixed, axes, prismatic, frame_of, R_cs, p_cs, R, p, t_out, wxyz_out):
    """Pose of every object o at every state Q[b]: frame ``frame_of[o]`` (chain frames as in the
    module docstring) times the constant (R_cs[o], p_cs[o]); t_out (N, O, 3), wxyz_out (N, O, 4)."""
    for b in range(Q.shape[0]):
        chain_frames(R_fixed, p_fixed, axes, prismatic, Q[b], R, p)
        for o in range(frame_of.shape[0]):
            f = frame_of[o]
            for i in range(3):
                t_out[b, o, i] = p[f, i] + R[f, i, 0] * p_cs[o, 0] + R[f, i, 1] * p_cs[o, 1] + R[f, i, 2] * p_cs[o, 2]
            m00 = R[f, 0, 0] * R_cs[o, 0, 0] + R[f, 0, 1] * R_cs[o, 1, 0] + R[f, 0, 2] * R_cs[o, 2, 0]
            m01 = R[f, 0, 0] * R_cs[o, 0, 1] + R[f, 0, 1] * R_cs[o, 1, 1] + R[f, 0, 2] * R_cs[o, 2, 1]
            m02 = R[f, 0, 0] * R_cs[o, 0, 2] + R[f, 0, 1] * R_cs[o, 1, 2] + R[f, 0, 2] * R_cs[o, 2, 2]
            m10 = R[f, 1, 0] * R_cs[o, 0, 0] + R[f, 1, 1] * R_cs[o, 1, 0] + R[f, 1, 2] * R_cs[o, 2, 0]
            m11 = R[f, 1, 0] * R_cs[o, 0, 1] + R[f, 1, 1] * R_cs[o, 1, 1] + R[f, 1, 2] * R_cs[o, 2, 1]
            m12 = R[f, 1, 0] * R_cs[o, 0, 2] + R[f, 1, 1] * R_cs[o, 1, 2] + R[f, 1, 2] * R_cs[o, 2, 2]
            m20 = R[f, 2, 0] * R_cs[o, 0, 0] + R[f, 2, 1] * R_cs[o, 1, 0] + R[f, 2, 2] * R_cs[o, 2, 0]
            m21 = R[f, 2, 0] * R_cs[o, 0, 1] + R[f, 2, 1] * R_cs[o, 1, 1] + R[f, 2, 2] * R_cs[o, 2, 1]
            m22 = R[f, 2, 0] * R_cs[o, 0, 2] + R[f, 2, 1] * R_cs[o, 1, 2] + R[f, 2, 2] * R_cs[o, 2, 2]
            _quat_wxyz(m00, m01, m02, m10, m11, m12, m20, m21, m22, wxyz_out[b, o])
