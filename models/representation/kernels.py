"""Compiled kernels of the analytic representation (numba, no GIL held).

The representation's dense stage (module docstring of ``analytic``) is a small computation per
seed and view — rotate K ≤ 1024 neighbours into the view frame, sort them by depth, and per
in-plane angle take the extreme closing coordinate of the slab in each depth bucket — done for
thousands of (seed, view) pairs. As array code it makes ~10 full passes over (seeds × views ×
angles × K) temporaries, memory-bound; fused into one loop per (seed, view) it stays in L1.

Arithmetic is float32 in a fixed order (numba compiles without fast-math, so no reassociation
or fused multiply-add), which makes the result the same on every x86-64 machine; the array
version's values depended on which BLAS kernel the machine's CPU selected.
"""

from __future__ import annotations

import numpy as np

from multigrasp.models.compiled import kernel

#: key quantisation of the closing coordinate: 0.1 mm per step; the offset keeps every
#: quantised coordinate inside the neighbourhood radius positive
QSCALE = 1.0e4
QZERO = 2048
#: sorted positions per key (the low bits of a key; at most 1024 neighbours)
POSITIONS = 1024
#: the key of "nothing here": y = 0 at sorted position 0 (neutral for both max and min, as the
#: seed, at y = 0, is always in the first bucket)
NEUTRAL = QZERO * POSITIONS

_SIGNATURE = (
    "void(float32[:, :, ::1], boolean[:, ::1], float32[:, :, :, ::1], float32[::1], "
    "float32[::1], float32[::1], float32, float32, "
    "int32[:, :, :, ::1], float32[:, :, ::1], float32[:, :, ::1], float32[:, :, ::1])"
)


@kernel(_SIGNATURE)
def contact_keys(
    rel, pad, frames, cos_a, sin_a, depths, x_min, half_height, kc, xs, ys, zs
):  # pragma: no cover - compiled; tested through AnalyticRepresentation
    """Contact keys of a block of seeds for every view, angle and depth.

    Args:
        rel: (C,K,3) float32 neighbour positions relative to the seed (neighbour 0 = the seed),
            metres.
        pad: (C,K) bool, padding slots (no neighbour).
        frames: (C,V,3,3) float32 angle-0 view frames, rows x, y, z axes.
        cos_a, sin_a: (A,) float32 cos and sin of the in-plane angles θ_a.
        depths: (D,) float32 bucket ends along x, increasing, metres; x_min the first start.
            The slab to depth j holds the points with x_min <= x <= depths[j].
        half_height: the slab's half extent along z, metres.
        kc: (C,V,2A,D) int32, written: per directed angle t (t < A the +y extreme of angle t,
            t ≥ A the -y extreme of angle t-A) and depth j, the key
            ``(floor(y·QSCALE + 0.5) + QZERO)·POSITIONS + slot`` of the slab's extreme point
            (of angle t mod A's y); the deepest point among those at the same quantised y for
            +y, the shallowest for -y. NEUTRAL (y = 0, slot 0: the seed) where no slab point
            lies beyond the seed's side.
        xs, ys, zs: (C,V,K) float32, written: neighbours' x, y, z in the angle-0 view frame,
            metres, by slot.
    """
    c_n, k_n = rel.shape[0], rel.shape[1]
    v_n, a_n, d_n = frames.shape[1], cos_a.shape[0], depths.shape[0]
    scale = np.float32(QSCALE)
    offset = np.float32(QZERO + 0.5)
    # The slab's points grouped by depth bucket (a counting sort by bucket: the order within a
    # bucket does not matter), with their y, z and the low bits of their keys, contiguous.
    count = np.empty(d_n + 1, np.int64)
    start = np.empty(d_n + 1, np.int64)
    bucket = np.empty(k_n, np.int64)
    gy = np.empty(k_n, np.float32)
    gz = np.empty(k_n, np.float32)
    # A point's 64-bit key is (quantised y << 42) + (code(x) << 10) + slot, code(x) an
    # order-preserving unsigned 32-bit code of x: one integer max/min is then the extreme
    # point, ties in y going to the deepest (max) or the shallowest (min) point, and 0 is the
    # neutral key (y = 0 before every point's x, slot 0).
    glow = np.empty(k_n, np.int64)
    low = np.empty(k_n, np.int64)
    for c in range(c_n):
        for v in range(v_n):
            f = frames[c, v]
            px, py, pz = xs[c, v], ys[c, v], zs[c, v]
            for j in range(k_n):
                r0, r1, r2 = rel[c, j, 0], rel[c, j, 1], rel[c, j, 2]
                px[j] = r0 * f[0, 0] + r1 * f[0, 1] + r2 * f[0, 2]
                py[j] = r0 * f[1, 0] + r1 * f[1, 1] + r2 * f[1, 2]
                pz[j] = r0 * f[2, 0] + r1 * f[2, 1] + r2 * f[2, 2]
            # Simple loops with selects instead of branches: LLVM vectorises them.
            xbits = px.view(np.int32)
            for j in range(k_n):
                x = px[j]
                b = np.int64(0)
                for i in range(d_n):
                    b += np.int64(x > depths[i])
                inside = (x >= x_min) & (not pad[c, j])
                bucket[j] = b if inside else d_n  # bucket D: in no slab
                bits = np.int64(xbits[j])
                code = (bits ^ 0x7FFFFFFF if bits < 0 else bits) + 2**31
                low[j] = (code << 10) + j
            count[:] = 0
            for j in range(k_n):
                count[bucket[j]] += 1
            start[0] = 0
            for i in range(d_n):
                start[i + 1] = start[i] + count[i]
            fill = start[:d_n].copy()
            for j in range(k_n):
                b = bucket[j]
                if b < d_n:
                    g = fill[b]
                    fill[b] += 1
                    gy[g], gz[g], glow[g] = py[j], pz[j], low[j]
            for a in range(a_n):
                ca, sa = cos_a[a], sin_a[a]
                top = np.int64(-(2**62))
                bot = np.int64(2**62)
                for i in range(d_n):
                    if count[i] == 0:  # an empty bucket adds the neutral key
                        top = max(top, 0)
                        bot = min(bot, 0)
                    for g in range(start[i], start[i + 1]):
                        yy = ca * gy[g] + sa * gz[g]
                        zz = ca * gz[g] - sa * gy[g]
                        q = np.int64(np.int32(np.floor(yy * scale + offset)) - np.int32(QZERO))
                        key = (q << 42) + glow[g]
                        # Outside the slab: the neutral key. (A select after computing the key,
                        # not a branch around it, lets LLVM vectorise the loop: ~7x faster.)
                        key = key if abs(zz) <= half_height else np.int64(0)
                        top = max(top, key)
                        bot = min(bot, key)
                    # Cumulative over depth: the slab to depth i holds every bucket before it.
                    kc[c, v, a, i] = ((top >> 42) + QZERO) * POSITIONS + (top & (POSITIONS - 1))
                    kc[c, v, a_n + a, i] = ((bot >> 42) + QZERO) * POSITIONS + (
                        bot & (POSITIONS - 1)
                    )


_SCORES_SIGNATURE = (
    "void(int32[:, :, :, ::1], float32[:, :, ::1], float32[:, :, ::1], float32[:, :, ::1], "
    "float32[:, :, ::1], float32[:, :, :, ::1], float32[:, ::1], float32[::1], float32[::1], "
    "float32[::1], float32[::1], float32[:, :, :, ::1], float32[:, :, :, ::1])"
)


@kernel(_SCORES_SIGNATURE)
def contact_scores(
    kc, xs, ys, zs, nrm, frames, safe_half, dir_cos, dir_sin, depths, params, scores, widths
):  # pragma: no cover - compiled; tested through AnalyticRepresentation
    """Scores and widths of every cell from its two contacts (``analytic``'s cell rules).

    Args:
        kc, xs, ys, zs: as written by :func:`contact_keys`, (C,V,2A,D) and (C,V,K).
        nrm: (C,K,3) float32 neighbour unit normals, cloud frame.
        frames: (C,V,3,3) float32 angle-0 view frames, rows x, y, z axes.
        safe_half: (C,D) float32 half-width (metres) up to which the neighbour list covers the
            slab at each depth; inf where the list is complete.
        dir_cos, dir_sin: (2A,) float32 cos and sin of the directed angles t·π/A.
        depths: (D,) float32 bucket ends, metres.
        params: float32 [width_margin, max_width, min_side, edge_slack, in_plane_min,
            unknown_mu, x_min + cut tolerance, min_tangent, max_tangent, cut tolerance]: a
            contact within the cut tolerance of the slab's top or bottom cut (metres) lies on
            a surface that runs on past it.
        scores, widths: (C,V,A,D) float32, written: antipodal scores in [0,1] (0 infeasible)
            and widths, metres, capped at max_width.
    """
    c_n, v_n, t_n, d_n = kc.shape
    a_n = t_n // 2
    margin, max_width, min_side, slack = params[0], params[1], params[2], params[3]
    in_plane_min, unknown_mu, top_cut = params[4], params[5], params[6]
    min_tangent, max_tangent, tol = params[7], params[8], params[9]
    one, zero = np.float32(1.0), np.float32(0.0)
    eps_cos, far_mu, eps_across = np.float32(1e-3), np.float32(1e3), np.float32(1e-6)
    for c in range(c_n):
        for v in range(v_n):
            keys = kc[c, v]
            px, py, pz = xs[c, v], ys[c, v], zs[c, v]
            f1, f2, f0 = frames[c, v, 1], frames[c, v, 2], frames[c, 0, 0]
            for a in range(a_n):
                for d in range(d_n):
                    e_pos = np.float32((keys[a, d] // POSITIONS - QZERO) / QSCALE)
                    e_neg = -np.float32((keys[a_n + a, d] // POSITIONS - QZERO) / QSCALE)
                    e_max = max(e_pos, e_neg)
                    raw = np.float32(2.0) * e_max + margin
                    widths[c, v, a, d] = min(raw, max_width)
                    feasible = (
                        (e_pos >= min_side)
                        & (e_neg >= min_side)
                        & (raw <= max_width)
                        # an extreme reaching the covered edge of a truncated neighbour list
                        # may continue past it: the cell's width is unknown
                        & (e_max < safe_half[c, d] - slack)
                    )
                    if not feasible:
                        scores[c, v, a, d] = zero
                        continue
                    mu_cell = zero
                    for t in (a, a_n + a):
                        j = keys[t, d] % POSITIONS
                        n0, n1, n2 = nrm[c, j, 0], nrm[c, j, 1], nrm[c, j, 2]
                        ny = n0 * f1[0] + n1 * f1[1] + n2 * f1[2]
                        nz = n0 * f2[0] + n1 * f2[1] + n2 * f2[2]
                        along_seed = n0 * f0[0] + n1 * f0[1] + n2 * f0[2]
                        ct, st = dir_cos[t], dir_sin[t]
                        # 1. observed normal against the outward closing direction
                        cos_a = ny * ct + nz * st
                        sin_a = np.sqrt(max(one - cos_a * cos_a, zero))
                        mu_obs = sin_a / max(cos_a, eps_cos) if cos_a > eps_cos else far_mu
                        in_plane = np.sqrt(max(one - along_seed * along_seed, zero))
                        trusted = (
                            (in_plane >= in_plane_min)
                            | (px[j] >= depths[d] - tol)
                            | (px[j] <= top_cut)
                        )
                        if trusted:
                            mu = mu_obs
                        else:
                            # 2. one-sided tangents to the neighbouring directed angles' contacts
                            mu = np.float32(-1.0)
                            for step in (1, -1):
                                i1 = keys[(t - step) % t_n, d] % POSITIONS
                                uy, uz = py[i1] - py[j], pz[i1] - pz[j]
                                length = np.float32(np.hypot(uy, uz))
                                if length < min_tangent:
                                    i2 = keys[(t - 2 * step) % t_n, d] % POSITIONS
                                    uy, uz = py[i2] - py[j], pz[i2] - pz[j]
                                    length = np.float32(np.hypot(uy, uz))
                                if (length >= min_tangent) & (length <= max_tangent):
                                    along = abs(uy * ct + uz * st)
                                    across = abs(-uy * st + uz * ct)
                                    mu = max(mu, along / max(across, eps_across))
                            if mu < zero:
                                mu = unknown_mu
                        mu_cell = max(mu_cell, mu)
                    score = np.float32(1.1) - max(mu_cell, np.float32(0.1))
                    scores[c, v, a, d] = min(max(score, zero), one)


@kernel()
def contact_friction_rows(
    points, normals, normal_of, rows, center, rotation, depth, x_min, half_height, params
):  # pragma: no cover - compiled; tested through analytic.contact_friction
    """(2,) float64 μ at the +y and -y contact of one parallel grasp on the raw points
    ``points[rows]`` with normals ``normals[normal_of[rows]]`` (``analytic.contact_friction``,
    which documents the rule; this is its single pass, no temporaries of the point set).
    params: (RUNS_ON lo, hi, RUNS_ON_TOLERANCE z, x, RUNS_ON_POINTS, OUTLINE_HALF_WINDOW,
    OUTLINE_BIN, OUTLINE_MIN_BINS)."""
    runs_lo, runs_hi, tol_z, tol_x = params[0], params[1], params[2], params[3]
    runs_points, window, bin_w, min_bins = params[4], params[5], params[6], params[7]
    n = len(rows)
    x = np.empty(n)
    y = np.empty(n)
    z = np.empty(n)
    ny = np.empty(n)
    for j in range(n):
        i = rows[j]
        d0 = np.float64(points[i, 0]) - center[0]
        d1 = np.float64(points[i, 1]) - center[1]
        d2 = np.float64(points[i, 2]) - center[2]
        x[j] = d0 * rotation[0, 0] + d1 * rotation[1, 0] + d2 * rotation[2, 0]
        y[j] = d0 * rotation[0, 1] + d1 * rotation[1, 1] + d2 * rotation[2, 1]
        z[j] = d0 * rotation[0, 2] + d1 * rotation[1, 2] + d2 * rotation[2, 2]
        k = normal_of[i]
        ny[j] = (
            np.float64(normals[k, 0]) * rotation[0, 1]
            + np.float64(normals[k, 1]) * rotation[1, 1]
            + np.float64(normals[k, 2]) * rotation[2, 1]
        )
    mu = np.full(2, np.nan)
    n_bins = int(np.floor(window / bin_w)) * 2 + 3
    lowest = -(n_bins // 2)
    for s in range(2):
        side = 1.0 if s == 0 else -1.0
        c = -1  # the contact: the farthest slab point along the closing side (first such)
        for j in range(n):
            if x[j] >= x_min and x[j] <= depth and abs(z[j]) <= half_height:
                if c < 0 or side * y[j] > side * y[c]:
                    c = j
        if c < 0:
            continue
        yc, zc, xc = side * y[c], z[c], x[c]
        count = 0
        for j in range(n):
            past = side * y[j] - yc
            in_slab = x[j] >= x_min and x[j] <= depth
            if (
                past > runs_lo
                and past <= runs_hi
                and abs(z[j] - zc) <= tol_z
                and abs(x[j] - xc) <= tol_x
                and not in_slab
            ):
                count += 1
        if count >= runs_points:
            cos = side * ny[c]
            mu[s] = np.sqrt(max(1.0 - cos * cos, 0.0)) / cos if cos > 1e-3 else 1e3
            continue
        # the outline: per band of z, the slab point farthest along the side (the first one)
        best = np.full(n_bins, -1)
        for j in range(n):
            if x[j] >= x_min and x[j] <= depth and abs(z[j] - zc) <= window:
                b = int(np.floor((z[j] - zc) / bin_w)) - lowest
                if best[b] < 0 or side * y[j] > side * y[best[b]]:
                    best[b] = j
        m = 0
        z_sum = 0.0
        y_sum = 0.0
        for b in range(n_bins):
            if best[b] >= 0:
                m += 1
                z_sum += z[best[b]]
                y_sum += side * y[best[b]]
        if m < min_bins:
            continue
        z_mean, y_mean = z_sum / m, y_sum / m
        num = 0.0
        den = 0.0
        for b in range(n_bins):
            if best[b] >= 0:
                dz = z[best[b]] - z_mean
                num += dz * (side * y[best[b]] - y_mean)
                den += dz * dz
        mu[s] = abs(num / den)
    return mu
