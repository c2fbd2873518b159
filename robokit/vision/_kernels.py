"""numba kernels of the camera model and of part detection (the numpy twins live in :mod:`robokit.vision.camera`
and :mod:`robokit.vision.detection`)."""

from __future__ import annotations

import numpy as np

from robokit._jit import jit


@jit
def undistort_kernel(xy_distorted, k, iterations, out):
    """Fixed-point inversion of OpenCV's distortion for every row of ``xy_distorted`` (N, 2).

    ``k`` (8,) = (k1, k2, p1, p2, k3, k4, k5, k6); writes the ideal normalised coordinates to
    ``out`` (N, 2). Same iteration as ``camera._undistort_numpy`` (and ``cv2.undistortPoints``),
    stopped early once a step moves the point by less than 1e-15.
    """
    k1, k2, p1, p2, k3, k4, k5, k6 = k[0], k[1], k[2], k[3], k[4], k[5], k[6], k[7]
    for i in range(xy_distorted.shape[0]):
        x0 = xy_distorted[i, 0]
        y0 = xy_distorted[i, 1]
        x = x0
        y = y0
        for _ in range(iterations):
            r2 = x * x + y * y
            r4 = r2 * r2
            r6 = r4 * r2
            icdist = (1.0 + k4 * r2 + k5 * r4 + k6 * r6) / (1.0 + k1 * r2 + k2 * r4 + k3 * r6)
            dx = 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x)
            dy = p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y
            xn = (x0 - dx) * icdist
            yn = (y0 - dy) * icdist
            converged = abs(xn - x) + abs(yn - y) < 1e-15
            x = xn
            y = yn
            if converged:  # the fixed point is reached: more steps change nothing
                break
        out[i, 0] = x
        out[i, 1] = y


@jit
def rect_fill_kernel(t, s, side, want, step, lo1, lo2, hi1, hi2, count):
    """How well the points ``(t, s)[side == want]`` fill their bounding rectangle in the (t, s) axes.

    Twin of ``detection._rect_fill`` (same slices and extents): for each of the two slicing
    directions, the points are cut into ``max(3, int(extent / step))`` slices; a slice's extent
    runs from its second smallest to its second largest coordinate across (its smallest and
    largest if it holds fewer than 3 points); the fill is the sum of the slices' extents times
    their width over the area of the rectangle through the extreme extents; returns the smaller
    of the two (0 for fewer than 3 points). ``lo1, lo2, hi1, hi2, count`` are work arrays of a
    length above any slice count.
    """
    n_pts = 0
    for i in range(t.shape[0]):
        if side[i] == want:
            n_pts += 1
    if n_pts < 3:
        return 0.0
    best = 1e300
    for direction in range(2):
        a = t if direction == 0 else s
        b = s if direction == 0 else t
        a0 = 1e300
        a1 = -1e300
        for i in range(a.shape[0]):
            if side[i] == want:
                a0 = min(a0, a[i])
                a1 = max(a1, a[i])
        n = max(3, int((a1 - a0) / step))
        n = min(n, lo1.shape[0])
        da = max(a1 - a0, 1e-9) / n
        for k in range(n):
            lo1[k] = 1e300
            lo2[k] = 1e300
            hi1[k] = -1e300
            hi2[k] = -1e300
            count[k] = 0
        for i in range(a.shape[0]):
            if side[i] != want:
                continue
            k = min(int((a[i] - a0) / da), n - 1)
            x = b[i]
            count[k] += 1
            if x < lo1[k]:
                lo2[k] = lo1[k]
                lo1[k] = x
            elif x < lo2[k]:
                lo2[k] = x
            if x > hi1[k]:
                hi2[k] = hi1[k]
                hi1[k] = x
            elif x > hi2[k]:
                hi2[k] = x
        total = 0.0
        b_lo = 1e300
        b_hi = -1e300
        for k in range(n):
            if count[k] == 0:
                continue
            lo = lo2[k] if count[k] >= 3 else lo1[k]
            hi = hi2[k] if count[k] >= 3 else hi1[k]
            total += hi - lo
            b_lo = min(b_lo, lo)
            b_hi = max(b_hi, hi)
        rect = n * da * (b_hi - b_lo)
        fill = total * da / rect if rect > 0 else 0.0
        best = min(best, fill)
    return best


@jit
def cut_fill_kernel(t, s, cuts, step, min_pts, side, lo1, lo2, hi1, hi2, count, out):
    """For each cut position ``cuts[j]`` across ``t``: the smaller fill (:func:`rect_fill_kernel`)
    of the two halves ``t < cut`` and ``t >= cut`` -> ``out[j]`` (0 if a half has fewer than
    ``min_pts`` points). ``side`` (N,) uint8 is a work array."""
    for j in range(cuts.shape[0]):
        n_left = 0
        for i in range(t.shape[0]):
            side[i] = 1 if t[i] < cuts[j] else 0
            n_left += side[i]
        if n_left < min_pts or t.shape[0] - n_left < min_pts:
            out[j] = 0.0
            continue
        f_left = rect_fill_kernel(t, s, side, 1, step, lo1, lo2, hi1, hi2, count)
        f_right = rect_fill_kernel(t, s, side, 0, step, lo1, lo2, hi1, hi2, count)
        out[j] = min(f_left, f_right)


@jit
def face_centre_kernel(rows, cols, v, zw, band, z_face, tol, brightness, fx, fy, cx, cy, R, eye):
    """Area centroid (world x, y; m) of a part's top face on the plane ``z = z_face``, for a camera
    without distortion. Twin of ``detection._face_centre_numpy``.

    The face's pixels: those of ``rows, cols`` (N,) at least ``brightness`` times as bright
    (``v``, uint8) as the lower median of the ``band`` pixels and not more than ``tol`` off the
    plane (``zw``; NaN without depth passes). Each pixel's ray
    ``d = R ((u - cx) / fx, (v - cy) / fy, 1)`` meets the plane at ``eye + s d``,
    ``s = (z_face - eye_z) / d_z``, and weighs ``s^2 / |d_z|`` (its patch's area). NaN if no
    pixel is a face pixel.
    """
    hist = np.zeros(256, np.int64)  # of the band's brightness: its lower median
    n_band = 0
    for i in range(rows.shape[0]):
        if band[i]:
            hist[v[i]] += 1
            n_band += 1
    half = (n_band + 1) // 2
    acc = 0
    med = 0
    for b in range(256):
        acc += hist[b]
        if acc >= half:
            med = b
            break
    v_min = brightness * med
    sw = 0.0
    sx = 0.0
    sy = 0.0
    for i in range(rows.shape[0]):
        if v[i] < v_min or abs(zw[i] - z_face) > tol:  # False for NaN
            continue
        x = (cols[i] - cx) / fx
        y = (rows[i] - cy) / fy
        dx = R[0, 0] * x + R[0, 1] * y + R[0, 2]
        dy = R[1, 0] * x + R[1, 1] * y + R[1, 2]
        dz = R[2, 0] * x + R[2, 1] * y + R[2, 2]
        s = (z_face - eye[2]) / dz
        w = s * s / abs(dz)
        sw += w
        sx += w * s * dx
        sy += w * s * dy
    if sw == 0.0:
        return np.nan, np.nan
    return eye[0] + sx / sw, eye[1] + sy / sw
