"""Pairwise downwash: the force and torque every UAV receives from the jets above it.

Implements eqs. 8-18 of the paper (docs/MODEL.md maps each equation to a line here)
as one numba kernel over ``(M, N)`` UAVs, M being all leading batch dimensions
flattened. Notation follows the paper: UAV "1" (index ``i``) is the top UAV whose jet
hits, UAV "2" (index ``j``) the one that is hit.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence

import numba
import numpy as np

from dwenv.physics.jet import (
    _GL_W,
    _GL_X,
    _HALF_TO_SIGMA,
    FORCE_GPD,
    FORCE_JET,
    FORCE_OMNI,
    disc_flux_scalar,
    force_model_code,
    gpd_accel_scalar,
    jet_accel_scalar,
    jet_sigma_scalar,
    omni_accel_scalar,
    overlap_fraction_scalar,
)
from dwenv.physics.params import STACK_RULES, DownwashParams
from dwenv.physics.threads import THREADED_FROM, get_threads
from dwenv.physics.vehicles import Vehicle, get_vehicle

_SIN_10 = math.sin(math.radians(10.0))
_SIN_80 = math.sin(math.radians(80.0))
STACK_SHADOW, STACK_ATTENUATE, STACK_ADD = (STACK_RULES.index(r) for r in STACK_RULES)
CELL_REACH = 2.5  # grid columns: this many times the narrowest jet's reach at its source


@numba.njit(cache=True, inline="always")
def lens_fraction_scalar(dist, r_jet, r_body):
    """Overlap area of a jet disc (``r_jet``) and a body disc (``r_body``) at centre
    distance ``dist``, over the body disc's area. Equal radii: :func:`overlap_fraction_scalar`."""
    if dist >= r_jet + r_body:
        return 0.0
    if dist <= abs(r_jet - r_body):
        small = min(r_jet, r_body)
        return small * small / (r_body * r_body)
    c1 = (dist * dist + r_jet * r_jet - r_body * r_body) / (2.0 * dist * r_jet)
    c2 = (dist * dist + r_body * r_body - r_jet * r_jet) / (2.0 * dist * r_body)
    k = (-dist + r_jet + r_body) * (dist + r_jet - r_body) * (dist - r_jet + r_body) * (
        dist + r_jet + r_body)
    area = r_jet * r_jet * math.acos(c1) + r_body * r_body * math.acos(c2) - 0.5 * math.sqrt(k)
    return area / (math.pi * r_body * r_body)


@numba.njit(cache=True, inline="always")
def _push(rot, b, j, a, ax, ay, az, dx, dy, rho, arm_coef, r_j, torque, vector_torque, sign,
          r00, r01, r10, r11, r20, r21):
    """``(fx, fy, fz, roll, pitch)``: the push of magnitude ``a`` along ``-axis`` on UAV j
    (world frame) and the roll and pitch accelerations of its torque, 0.0 where the law
    adds none (adding +0.0 leaves every sum's bits as they are: the sums start at +0.0
    and so are never -0.0).

    ``arm_coef`` is the lever arm over ``rho``: the push acts at ``-arm_coef (d_x, d_y)``
    from UAV j's centre in the top UAV's frame, toward the jet axis.
    """
    fx = -a * ax  # eqs. 11-13: a_dw_I = a_dw R_IB1 e3, with a_dw < 0 (downward)
    fy = -a * ay
    fz = -a * az
    if not torque or rho == 0.0:
        return fx, fy, fz, 0.0, 0.0
    inertia = r_j * r_j / 4.0  # eq. 14's I: thin disc about a diameter, per unit mass
    # UAV 2's body axes (columns of R_IB2)
    s00, s01, s02 = rot[b, j, 0, 0], rot[b, j, 0, 1], rot[b, j, 0, 2]
    s10, s11, s12 = rot[b, j, 1, 0], rot[b, j, 1, 1], rot[b, j, 1, 2]
    s20, s21, s22 = rot[b, j, 2, 0], rot[b, j, 2, 1], rot[b, j, 2, 2]
    if vector_torque:
        # Force applied at the centroid of what is intercepted, back toward the jet
        # axis: r = R_IB1 (-c d_x, -c d_y, 0). tau = r x F (per mass).
        rx = -arm_coef * (r00 * dx + r01 * dy)
        ry = -arm_coef * (r10 * dx + r11 * dy)
        rz = -arm_coef * (r20 * dx + r21 * dy)
        tx = ry * fz - rz * fy  # eq. 14 as a vector: tau = r x F
        ty = rz * fx - rx * fz
        tz = rx * fy - ry * fx
        # into UAV 2's body frame: R_B2I tau; roll about body x, pitch about y
        return (fx, fy, fz, sign * (s00 * tx + s10 * ty + s20 * tz) / inertia,
                sign * (s01 * tx + s11 * ty + s21 * tz) / inertia)
    else:
        # eq. 16: F_perp = e3^T R_B2I a_dw_I (negative: pushes down)
        f_perp = s02 * fx + s12 * fy + s22 * fz
        # eq. 17: alpha = 2 sqrt(d_x^2 + d_y^2) F_perp / r_uav^2, as a magnitude
        alpha = 2.0 * rho * abs(f_perp) / (r_j * r_j)
        # eq. 18's signs: roll > 0 if d_y < 0, pitch > 0 if d_x > 0 (paper);
        # r x F gives the opposite of both.
        s_roll = sign * (1.0 if dy > 0.0 else -1.0)
        s_pitch = sign * (-1.0 if dx > 0.0 else 1.0)
        # eq. 18: beta = atan(|d_x| / |d_y|) <= 10 deg <=> |d_x| / rho <= sin(10 deg)
        sin_beta = abs(dx) / rho
        if sin_beta <= _SIN_10:
            return fx, fy, fz, s_roll * alpha, 0.0
        if sin_beta >= _SIN_80:
            return fx, fy, fz, 0.0, s_pitch * alpha
        return fx, fy, fz, s_roll * math.sqrt(2.0) * alpha, s_pitch * math.sqrt(2.0) * alpha


@numba.njit(cache=True, inline="always")
def _emit(push, direct, lin, ang, b, j, p_j, p_val, row, n):
    """One push (:func:`_push`) on UAV j: added to episode b's sums (``direct``), or kept
    as push ``n`` of row ``row`` of ``p_j`` / ``p_val``."""
    if direct:
        lin[b, j, 0] += push[0]
        lin[b, j, 1] += push[1]
        lin[b, j, 2] += push[2]
        ang[b, j, 0] += push[3]
        ang[b, j, 1] += push[4]
    else:
        p_j[row, n] = j
        for c in range(5):
            p_val[row, n, c] = push[c]


@numba.njit(cache=True)
def _build_grid(pos_b, cell, start, items, cell_of):
    """Bin UAVs into square horizontal cells (vertical columns) of side ``cell``.

    Returns (x0, y0, nx, ny); ``items[start[c]:start[c + 1]]`` are cell c's UAVs from
    the lowest up (a counting sort by cell, then an insertion sort by height in each
    cell, which holds about one UAV)."""
    n = pos_b.shape[0]
    x0, y0 = pos_b[0, 0], pos_b[0, 1]
    x1, y1 = x0, y0
    for j in range(n):
        x0 = min(x0, pos_b[j, 0])
        x1 = max(x1, pos_b[j, 0])
        y0 = min(y0, pos_b[j, 1])
        y1 = max(y1, pos_b[j, 1])
    nx = int((x1 - x0) / cell) + 1
    ny = int((y1 - y0) / cell) + 1
    start[: nx * ny + 1] = 0
    for j in range(n):
        c = min(int((pos_b[j, 0] - x0) / cell), nx - 1) * ny + min(
            int((pos_b[j, 1] - y0) / cell), ny - 1)
        cell_of[j] = c
        start[c + 1] += 1
    for c in range(nx * ny):
        start[c + 1] += start[c]
    fill = start[: nx * ny].copy()
    for j in range(n):
        c = cell_of[j]
        q = fill[c]
        while q > start[c] and pos_b[items[q - 1], 2] > pos_b[j, 2]:  # by height
            items[q] = items[q - 1]
            q -= 1
        items[q] = j
        fill[c] += 1
    return x0, y0, nx, ny


@numba.njit(cache=True)
def _columns(pos_b, start, items, cell_of, min_cell):
    """The column grid of one episode: columns of side ``min_cell`` (the reach of a jet
    at its source, times ``CELL_REACH``), or wider where the scene holds fewer than one
    UAV per column that wide; at most 4 N columns.

    Returns (x0, y0, nx, ny, cell, lowest z)."""
    n = pos_b.shape[0]
    zlo, xlo, xhi, ylo, yhi = pos_b[0, 2], pos_b[0, 0], pos_b[0, 0], pos_b[0, 1], pos_b[0, 1]
    for j in range(n):
        zlo = min(zlo, pos_b[j, 2])
        xlo, xhi = min(xlo, pos_b[j, 0]), max(xhi, pos_b[j, 0])
        ylo, yhi = min(ylo, pos_b[j, 1]), max(yhi, pos_b[j, 1])
    cell = max(math.sqrt(max((xhi - xlo) * (yhi - ylo), 1e-12) / n), min_cell, 0.05)
    while (int((xhi - xlo) / cell) + 1) * (int((yhi - ylo) / cell) + 1) > 4 * n:
        cell *= 1.5
    x0, y0, nx, ny = _build_grid(pos_b, cell, start, items, cell_of)
    return x0, y0, nx, ny, cell, zlo


@numba.njit(cache=True, inline="always")
def _deeper(depth, idx, a, b):
    """Whether hit ``a`` flies after hit ``b`` in the stack rule's order: by depth, and
    by UAV index at equal depths (the order all-pairs finds them in)."""
    return depth[a] > depth[b] or (depth[a] == depth[b] and idx[a] > idx[b])


SORT_BY_NUMPY = 24  # hits from which numpy's sort is faster than an insertion sort


@numba.njit(cache=True)
def _sort_hits(depth, idx, order, n):
    """``order[:n]``: the hits ``0 .. n - 1`` in the stack rule's order (:func:`_deeper`:
    by depth, then by UAV index, the order all-pairs finds them in). An insertion sort
    for a few hits (most sources: 1-3 at N = 20); from ``SORT_BY_NUMPY`` on, numpy's
    sort by depth and then an insertion pass, linear where no two depths are equal (the
    30-56 hits of a UAV near the top of a 1000-UAV swarm, where an insertion sort alone
    is quadratic; until the thirty-fifth session it did every source). The keys are
    distinct, so each way gives the one order."""
    if n >= SORT_BY_NUMPY:
        by_depth = np.argsort(depth[:n])
        for k in range(n):
            order[k] = by_depth[k]
    else:
        for k in range(n):
            order[k] = k
    for k in range(1, n):
        q = k
        while q > 0 and _deeper(depth, idx, order[q - 1], order[q]):
            order[q - 1], order[q] = order[q], order[q - 1]
            q -= 1


@numba.njit(cache=True, inline="always")
def _depth_interval(wx, wy, hx, hy, s2, big_r, rb, depth_max):
    """The depths ``d`` in ``[0, depth_max]`` at which ``|w + d a_h| <= big_r + rb d``:
    where a disc of reach ``big_r + rb d`` about the axis' horizontal trace
    ``-d a_h`` (``a_h = (hx, hy)``, ``s2 = |a_h|^2``) covers the point ``w``.

    ``|w + d a_h| - (big_r + rb d)`` is convex in ``d`` (a norm of an affine map less an
    affine map), so the depths form one interval; squared, the condition is the
    quadratic ``A d^2 + 2 B d + C <= 0`` with ``A = s2 - rb^2``. Returns ``(lo, hi)``,
    ``lo > hi`` when there is none. The caller widens ``big_r`` by a rounding margin."""
    a = s2 - rb * rb
    bq = wx * hx + wy * hy - big_r * rb
    c = wx * wx + wy * wy - big_r * big_r
    disc = bq * bq - a * c
    if disc < 0.0:
        # no root: the sign of A everywhere (A = 0 leaves B = 0 here, and C's sign)
        return (0.0, depth_max) if a < 0.0 or (a == 0.0 and c <= 0.0) else (1.0, 0.0)
    sq = math.sqrt(disc)
    q = -(bq + sq) if bq >= 0.0 else -(bq - sq)  # the roots are q / A and C / q
    if a == 0.0:
        if q == 0.0:  # A = B = 0: C alone
            return (0.0, depth_max) if c <= 0.0 else (1.0, 0.0)
        r = c / q  # the linear case: one root, f = 2 B d + C
        return (max(r, 0.0), depth_max) if bq < 0.0 else (0.0, min(r, depth_max))
    r1 = q / a
    r2 = c / q if q != 0.0 else r1
    lo, hi = min(r1, r2), max(r1, r2)
    if a > 0.0:  # between the roots
        return max(lo, 0.0), min(hi, depth_max)
    # A < 0: outside the roots; one side lies at negative reach, so the hull of the two
    # pieces within [0, depth_max] is the interval (both kept: rounding stays covered)
    first = lo >= 0.0
    last = hi <= depth_max
    if first and last:
        return 0.0, depth_max
    if first:
        return 0.0, min(lo, depth_max)
    if last:
        return max(hi, 0.0), depth_max
    return 1.0, 0.0


@numba.njit(cache=True)
def _cone_candidates(pos_b, i, hx, hy, az, s_tilt, depth_max, ra, rb, x0, y0, nx, ny,
                     cell, start, items, cand):
    """UAVs the jet of UAV i can touch: at a depth ``d`` in ``[0, depth_max]`` below it
    along its axis ``a = (hx, hy, az)`` (the body z axis; ``s_tilt = |a_h|``), and within
    its reach ``ra + rb d`` of the axis there. Returns their number; they are in cell
    order.

    Seen from above, such a UAV lies within the reach of the axis' horizontal trace
    ``p_i - d a_h``. For each column near the trace, the depths at which the reach (plus
    the column's half-diagonal) covers the column's centre form one interval
    ``[d_lo, d_hi]`` (:func:`_depth_interval`), and a UAV hit there has a height within
    ``z_i - d a_z +- reach(d_hi) s_tilt`` (its offset from the axis, at most the reach,
    tilts by ``s_tilt``). Columns list their UAVs from the lowest up, so each column's
    scan skips those below that band and stops at the first above it; each UAV in the
    band then passes the cone test itself. Every bound carries a rounding margin
    (``tol``); the kernel's exact tests follow.

    Unsorted on purpose: a source adds one push to each UAV it hits, so the order of its
    hits changes no sum, and the stack rule orders them by (depth, index) itself."""
    ax, ay, az_i = pos_b[i, 0], pos_b[i, 1], pos_b[i, 2]
    bx, by = ax - depth_max * hx, ay - depth_max * hy
    reach = ra + rb * depth_max
    tol = 1e-7 * (1.0 + reach + depth_max)  # rounding margin: the exact tests follow
    r = reach + tol
    lo_x = int(math.floor((min(ax, bx) - r - x0) / cell))
    hi_x = int(math.floor((max(ax, bx) + r - x0) / cell))
    lo_y = int(math.floor((min(ay, by) - r - y0) / cell))
    hi_y = int(math.floor((max(ay, by) + r - y0) / cell))
    s2 = hx * hx + hy * hy
    half_diag = 0.70710679 * cell + tol  # >= sqrt(2) / 2 cell
    big_r = ra + half_diag + tol
    z_high = az_i + reach * s_tilt + tol  # no UAV above this is within reach
    m = 0
    for cx in range(max(lo_x, 0), min(hi_x, nx - 1) + 1):
        wx = x0 + (cx + 0.5) * cell - ax
        for cy in range(max(lo_y, 0), min(hi_y, ny - 1) + 1):
            c = cx * ny + cy
            if start[c] == start[c + 1] or pos_b[items[start[c]], 2] > z_high:
                continue  # empty, or its lowest UAV above any the cone reaches
            wy = y0 + (cy + 0.5) * cell - ay
            d_lo, d_hi = _depth_interval(wx, wy, hx, hy, s2, big_r, rb, depth_max)
            if d_lo > d_hi + tol:
                continue  # the cone never covers this column
            lift = (ra + rb * d_hi) * s_tilt + tol
            z_top = az_i - max(d_lo - tol, 0.0) * az + lift
            z_bot = az_i - (d_hi + tol) * az - lift
            for q in range(start[c], start[c + 1]):
                j = items[q]
                zj = pos_b[j, 2]
                if zj > z_top:
                    break  # this and every UAV above it in the column are out of reach
                if zj < z_bot or j == i:
                    continue
                ex, ey, ez = pos_b[j, 0] - ax, pos_b[j, 1] - ay, zj - az_i
                depth = -(hx * ex + hy * ey + az * ez)
                if depth < -tol or depth > depth_max + tol:
                    continue
                rho2 = ex * ex + ey * ey + ez * ez - depth * depth
                reach_j = ra + rb * max(depth, 0.0) + tol
                if rho2 <= reach_j * reach_j + tol:
                    cand[m] = j
                    m += 1
    return m


@numba.njit(cache=True)
def _kernel_constants(radius, origin, spread, cutoff, force_model, use_grid):
    """What every source's search shares: ``(grid, r_max, k_sigma, sigma_cut,
    min_cell)``. The grid applies where a jet's horizontal reach is bounded: the jet
    model (a cone: reach r_max + 4 sigma(depth), to the cutoff's depth) and the bounded
    and paper laws (r_i + r_max at any depth). The peers' formulas search all pairs."""
    jet = force_model == FORCE_JET
    grid = use_grid and (jet or force_model != FORCE_GPD and force_model != FORCE_OMNI)
    r_max = 0.0
    for j in range(radius.shape[0]):
        r_max = max(r_max, radius[j])
    k_sigma = 4.0 * spread * _HALF_TO_SIGMA  # reach grows 4 sigma per metre of depth
    sigma_cut = r_max / math.sqrt(2.0 * cutoff)  # no share above the cutoff beyond it
    # columns about as wide as the narrowest jet's reach at its source
    min_cell = 0.0
    if grid:
        src_min = math.inf  # the narrowest jet at its source: r_i (paper, bounded) or
        for j in range(radius.shape[0]):  # 4 sigma(0) = k_sigma origin_i r_i (jet)
            src_min = min(src_min, (k_sigma * origin[j] if jet else 1.0) * radius[j])
        min_cell = CELL_REACH * (r_max + src_min)
    return grid, r_max, k_sigma, sigma_cut, min_cell


@numba.njit(cache=True)
def _pushes(pos, rot, thrust, radius, mass, a_exert, rotor_area, rotor_radius, eta, origin,
            force_model, c_d, z_min, spread, cutoff, stack_rule, gpd_c1, gpd_c2, gpd_c3,
            omni_kr, omni_kz, tilt, torque, area_overlap, vector_torque, sign, gl_x, gl_w,
            grid, r_max, k_sigma, sigma_cut, min_cell, b0, b1, i0, i1, build, geo, start,
            items, cell_of, cand, h_j, h_f, order, direct, p_j, p_val, p_m, lin, ang):
    """The pushes of the jets of UAVs ``i0 .. i1 - 1`` in episodes ``b0 .. b1 - 1``, each
    source's in the order the kernels add them (each UAV it hits once).

    ``direct``: each source's pushes are added to ``lin`` (B, N, 3) and ``ang`` (B, N, 2)
    at once, in source order. Otherwise (one episode) source ``i``'s are kept in row
    ``i - i0`` of ``p_j`` (W, N) and ``p_val`` (W, N, 5) and their number in
    ``p_m[i - i0]``, for the caller to add in source order (:func:`_add_pushes`).
    ``build``: each episode's column grid is built here into ``start`` / ``items`` /
    ``cell_of``; otherwise they and ``geo`` (x0, y0, cell, lowest z, nx, ny) hold episode
    ``b0``'s already. ``cand``, ``h_j``, ``h_f`` (7, N) and ``order`` are scratch."""
    n_uav = pos.shape[1]
    jet = force_model == FORCE_JET
    ordered = jet and stack_rule != STACK_ADD
    # per-source buffers of the jet model's hits, flown in depth order for the stack rule
    h_depth, h_a, h_coef, h_dx, h_dy, h_rho, h_block = (h_f[0], h_f[1], h_f[2], h_f[3],
                                                        h_f[4], h_f[5], h_f[6])
    x0, y0, cell, zlo = geo[0], geo[1], geo[2], geo[3]
    nx, ny = int(geo[4]), int(geo[5])
    for b in range(b0, b1):
        if grid and build:
            x0, y0, nx, ny, cell, zlo = _columns(pos[b], start, items, cell_of, min_cell)
        for i in range(i0, i1):
            row = 0 if direct else i - i0
            t_i = thrust[b, i]
            if t_i <= 0.0:  # no thrust, no jet (every model)
                if not direct:
                    p_m[row] = 0
                continue
            # Columns of R_IB1 (body x, y, z axes in world); identity when the jet is
            # taken as vertical (Fig. 4a).
            if tilt:
                r00, r01, r02 = rot[b, i, 0, 0], rot[b, i, 0, 1], rot[b, i, 0, 2]
                r10, r11, r12 = rot[b, i, 1, 0], rot[b, i, 1, 1], rot[b, i, 1, 2]
                r20, r21, r22 = rot[b, i, 2, 0], rot[b, i, 2, 1], rot[b, i, 2, 2]
            else:
                r00, r01, r02 = 1.0, 0.0, 0.0
                r10, r11, r12 = 0.0, 1.0, 0.0
                r20, r21, r22 = 0.0, 0.0, 1.0
            px, py, pz = pos[b, i, 0], pos[b, i, 1], pos[b, i, 2]
            r_i = radius[i]
            n_hit = 0
            n_push = 0
            m = n_uav
            use_cand = False
            if grid:
                # Where can UAV i's jet touch anyone? A UAV at depth d below it (body
                # frame) and rho from its axis lies, seen from above, within rho of
                # p_i - d a_h (a = the body z axis), and its height satisfies
                # d a_z <= (z_i - z_j) + rho sin(tilt). With rho <= reach(d) = ra + rb d
                # that bounds d by D, and the UAVs within reach(D) of that segment are all
                # the jet can touch. Tilted past the point where the bound fails (a_z <=
                # rb sin(tilt)), or where the capsule covers a quarter of the scene, the
                # source searches all pairs.
                if jet:
                    ra = r_max + k_sigma * origin[i] * r_i
                    rb = k_sigma
                    d_cut = sigma_cut / (spread * _HALF_TO_SIGMA) - origin[i] * r_i
                else:
                    ra = r_i + r_max
                    rb = 0.0
                    d_cut = math.inf
                s_tilt = math.sqrt(max(0.0, 1.0 - r22 * r22))
                den = r22 - rb * s_tilt
                if den > 1e-9:
                    d_max = max(min(d_cut, ((pz - zlo) + ra * s_tilt) / den), 0.0)
                    reach_max = ra + rb * d_max
                    # a capsule over a quarter of the scene saves less than it costs
                    box = (d_max * abs(r02) + 2.0 * reach_max) * (
                        d_max * abs(r12) + 2.0 * reach_max)
                    if box < 0.25 * nx * ny * cell * cell:
                        m = _cone_candidates(pos[b], i, r02, r12, r22, s_tilt, d_max, ra,
                                             rb, x0, y0, nx, ny, cell, start, items, cand)
                        use_cand = True
            # j: every UAV in index order, or the grid's candidates in cell order (each j
            # gets one push from source i, so the order changes no sum)
            q = -1
            j = -1
            while True:
                if use_cand:
                    q += 1
                    if q >= m:
                        break
                    j = cand[q]
                else:
                    j += 1
                    if j >= n_uav:
                        break
                if j == i:
                    continue
                ex = pos[b, j, 0] - px
                ey = pos[b, j, 1] - py
                ez = pos[b, j, 2] - pz
                # eq. 9: d_12 = R_B1I (p2 - p1)
                dz = r02 * ex + r12 * ey + r22 * ez
                if dz >= 0.0:
                    continue  # not below UAV 1 in its body frame
                dx = r00 * ex + r10 * ey + r20 * ez
                dy = r01 * ex + r11 * ey + r21 * ez
                rho2 = dx * dx + dy * dy
                r_j = radius[j]
                depth = -dz
                mass_ratio = mass[i] / mass[j]  # the push is a force from UAV i on UAV j
                if jet:
                    sigma = jet_sigma_scalar(depth, r_i, spread, origin[i])
                    if r_j * r_j < 2.0 * cutoff * sigma * sigma:
                        continue  # intercepted share < 1 - exp(-R^2/2s^2) < cutoff
                    reach = r_j + 4.0 * sigma
                    if rho2 > reach * reach:
                        continue  # the disc lies beyond 4 sigma: share < 3.2e-5 < cutoff
                    rho = math.sqrt(rho2)
                    share, centroid = disc_flux_scalar(rho, r_j, sigma, gl_x, gl_w)
                    if share <= 0.0:
                        continue
                    a = eta[j] * t_i * mass_ratio * share
                    coef = centroid / rho if rho > 0.0 else 0.0
                    if ordered:
                        h_j[n_hit] = j
                        h_depth[n_hit] = depth
                        h_a[n_hit] = a
                        h_coef[n_hit] = coef
                        h_dx[n_hit] = dx
                        h_dy[n_hit] = dy
                        h_rho[n_hit] = rho
                        h_block[n_hit] = share if stack_rule == STACK_SHADOW else eta[j] * share
                        n_hit += 1
                        continue
                elif force_model == FORCE_GPD or force_model == FORCE_OMNI:
                    rho = math.sqrt(rho2)
                    if force_model == FORCE_GPD:
                        if rho >= 10.0:
                            continue  # its loop's horizontal reach
                        a, sigma = gpd_accel_scalar(depth, rho, rotor_radius[i], mass[j],
                                                    gpd_c1, gpd_c2, gpd_c3, z_min)
                    else:
                        a, sigma = omni_accel_scalar(depth, rho, t_i * mass_ratio, omni_kr,
                                                     omni_kz)
                    if a <= 0.0:
                        continue
                    coef = 0.0
                    if rho > 0.0 and sigma > 0.0:
                        coef = disc_flux_scalar(rho, r_j, sigma, gl_x, gl_w)[1] / rho
                else:
                    r_sum = r_i + r_j
                    if rho2 > r_sum * r_sum:
                        continue  # outside the jet (section II.B)
                    rho = math.sqrt(rho2)
                    # eq. 10 (or its bounded form), a positive magnitude here
                    a = jet_accel_scalar(depth, t_i, c_d, a_exert[j], rotor_area[i], z_min,
                                         force_model) * mass_ratio
                    if r_i == r_j:
                        if area_overlap:
                            a *= overlap_fraction_scalar(rho, r_j)
                        coef = 0.5  # lens centroid half-way between equal discs
                    else:
                        if area_overlap:
                            a *= lens_fraction_scalar(rho, r_i, r_j)
                        # middle of the lens' extent along the line of centres
                        coef = 0.5 * (rho - r_i + r_j) / rho if rho > 0.0 else 0.0
                push = _push(rot, b, j, a, r02, r12, r22, dx, dy, rho, coef, r_j, torque,
                             vector_torque, sign, r00, r01, r10, r11, r20, r21)
                _emit(push, direct, lin, ang, b, j, p_j, p_val, row, n_push)
                n_push += 1
            # stack rule: each jet reaches a UAV through the UAVs above it in the jet
            if n_hit > 0:
                _sort_hits(h_depth, h_j, order, n_hit)
            passed = 1.0
            k = 0
            while k < n_hit:
                e = k
                while e < n_hit and h_depth[order[e]] == h_depth[order[k]]:
                    e += 1
                for q in range(k, e):  # UAVs at one depth do not shade each other
                    h = order[q]
                    j = h_j[h]
                    push = _push(rot, b, j, h_a[h] * passed, r02, r12, r22, h_dx[h], h_dy[h],
                                 h_rho[h], h_coef[h], radius[j], torque, vector_torque,
                                 sign, r00, r01, r10, r11, r20, r21)
                    _emit(push, direct, lin, ang, b, j, p_j, p_val, row, n_push)
                    n_push += 1
                for q in range(k, e):
                    passed *= 1.0 - h_block[order[q]]
                k = e
            if not direct:
                p_m[row] = n_push


@numba.njit(cache=True, inline="always")
def _add_pushes(lin, ang, b, p_j, p_val, m):
    """Add ``m`` pushes of one source (:func:`_pushes`) to episode b's sums."""
    for q in range(m):
        j = p_j[q]
        lin[b, j, 0] += p_val[q, 0]
        lin[b, j, 1] += p_val[q, 1]
        lin[b, j, 2] += p_val[q, 2]
        ang[b, j, 0] += p_val[q, 3]
        ang[b, j, 1] += p_val[q, 4]


@numba.njit(cache=True)
def _downwash_kernel(pos, rot, thrust, radius, mass, a_exert, rotor_area, rotor_radius,
                     eta, origin, force_model, c_d, z_min, spread, cutoff, stack_rule,
                     gpd_c1, gpd_c2, gpd_c3, omni_kr, omni_kz, tilt, torque, area_overlap,
                     vector_torque, paper_sign, gl_x, gl_w, use_grid, lin, ang):
    """Add every jet's pushes to ``lin`` (B, N, 3) and ``ang`` (B, N, 2) in one thread:
    episode by episode, source by source in index order (:func:`_pushes`)."""
    n_batch, n_uav = thrust.shape
    grid, r_max, k_sigma, sigma_cut, min_cell = _kernel_constants(
        radius, origin, spread, cutoff, force_model, use_grid)
    s = _scratch(n_uav, 1)
    sign = -1.0 if paper_sign else 1.0
    _pushes(pos, rot, thrust, radius, mass, a_exert, rotor_area, rotor_radius, eta, origin,
            force_model, c_d, z_min, spread, cutoff, stack_rule, gpd_c1, gpd_c2, gpd_c3,
            omni_kr, omni_kz, tilt, torque, area_overlap, vector_torque, sign, gl_x, gl_w,
            grid, r_max, k_sigma, sigma_cut, min_cell, 0, n_batch, 0, n_uav, True, _NO_GEO,
            s[0], s[1], s[2], s[3], s[4], s[5], s[6], True, s[7], s[8], s[9], lin, ang)


WAVE_PUSHES = 100_000  # pushes kept at once by the threaded kernel's waves (4 MB)


@numba.njit(cache=True, parallel=True)
def _downwash_kernel_threads(pos, rot, thrust, radius, mass, a_exert, rotor_area,
                             rotor_radius, eta, origin, force_model, c_d, z_min, spread,
                             cutoff, stack_rule, gpd_c1, gpd_c2, gpd_c3, omni_kr, omni_kz,
                             tilt, torque, area_overlap, vector_torque, paper_sign, gl_x,
                             gl_w, use_grid, n_threads, lin, ang):
    """:func:`_downwash_kernel` on ``n_threads`` threads, the same sums bit for bit.

    With at least ``n_threads`` episodes, each thread takes whole episodes (their rows
    of ``lin`` / ``ang`` are its own, and it adds in the one-thread order). With fewer,
    one episode at a time: its sources in waves, each wave's sources shared among the
    threads with every source's pushes kept, then added source by source in index order,
    so each UAV's sum is taken in the one-thread order."""
    n_batch, n_uav = thrust.shape
    grid, r_max, k_sigma, sigma_cut, min_cell = _kernel_constants(
        radius, origin, spread, cutoff, force_model, use_grid)
    sign = -1.0 if paper_sign else 1.0
    if n_batch >= n_threads:
        for c in numba.prange(n_threads):
            s = _scratch(n_uav, 1)
            _pushes(pos, rot, thrust, radius, mass, a_exert, rotor_area, rotor_radius, eta,
                    origin, force_model, c_d, z_min, spread, cutoff, stack_rule, gpd_c1,
                    gpd_c2, gpd_c3, omni_kr, omni_kz, tilt, torque, area_overlap,
                    vector_torque, sign, gl_x, gl_w, grid, r_max, k_sigma, sigma_cut,
                    min_cell, c * n_batch // n_threads, (c + 1) * n_batch // n_threads, 0,
                    n_uav, True, _NO_GEO, s[0], s[1], s[2], s[3], s[4], s[5], s[6], True,
                    s[7], s[8], s[9], lin, ang)
        return
    chunks = 4 * n_threads  # smaller shares than threads, for the uneven sources
    wave = max(chunks, min(n_uav, WAVE_PUSHES // max(n_uav, 1)))
    g = _scratch(n_uav, wave)  # the episode's grid and the wave's pushes
    cand = np.empty((chunks, n_uav), dtype=np.int64)
    h_j = np.empty((chunks, n_uav), dtype=np.int64)
    h_f = np.empty((chunks, 7, n_uav))
    order = np.empty((chunks, n_uav), dtype=np.int64)
    geo = _NO_GEO.copy()
    for b in range(n_batch):
        if grid:
            x0, y0, nx, ny, cell, zlo = _columns(pos[b], g[0], g[1], g[2], min_cell)
            geo[0], geo[1], geo[2], geo[3], geo[4], geo[5] = x0, y0, cell, zlo, nx, ny
        for w0 in range(0, n_uav, wave):
            w1 = min(w0 + wave, n_uav)
            for c in numba.prange(chunks):
                i0 = w0 + c * (w1 - w0) // chunks
                i1 = w0 + (c + 1) * (w1 - w0) // chunks
                r0, r1 = i0 - w0, i1 - w0
                _pushes(pos, rot, thrust, radius, mass, a_exert, rotor_area, rotor_radius,
                        eta, origin, force_model, c_d, z_min, spread, cutoff, stack_rule,
                        gpd_c1, gpd_c2, gpd_c3, omni_kr, omni_kz, tilt, torque,
                        area_overlap, vector_torque, sign, gl_x, gl_w, grid, r_max,
                        k_sigma, sigma_cut, min_cell, b, b + 1, i0, i1, False, geo, g[0],
                        g[1], g[2], cand[c], h_j[c], h_f[c], order[c], False,
                        g[7][r0:r1], g[8][r0:r1], g[9][r0:r1], lin, ang)
            for r in range(w1 - w0):
                _add_pushes(lin, ang, b, g[7][r], g[8][r], g[9][r])


_NO_GEO = np.array([0.0, 0.0, 1.0, 0.0, 1.0, 1.0])  # x0, y0, cell, lowest z, nx, ny


@numba.njit(cache=True)
def _scratch(n_uav, rows):
    """One caller's buffers for :func:`_pushes`: the grid (start, items, cell_of), the
    search and stack scratch (cand, h_j, h_f, order), and ``rows`` rows of pushes."""
    return (np.zeros(4 * n_uav + 2, dtype=np.int64), np.empty(n_uav, dtype=np.int64),
            np.empty(n_uav, dtype=np.int64), np.empty(n_uav, dtype=np.int64),
            np.empty(n_uav, dtype=np.int64), np.empty((7, n_uav)),
            np.empty(n_uav, dtype=np.int64), np.empty((rows, n_uav), dtype=np.int64),
            np.empty((rows, n_uav, 5)), np.zeros(rows, dtype=np.int64))


@numba.njit(cache=True, inline="always")
def pair_hit_r2(radii, i, j, hit_r2):
    """Squared hit radius of the pair (i, j): ``hit_r2`` in a homogeneous fleet (``radii``
    empty), else ``(r_i + r_j)^2``, where the two discs begin to overlap."""
    if radii.shape[0] == 0:
        return hit_r2
    s = radii[i] + radii[j]
    return s * s


@numba.njit(cache=True)
def _jet_hits_kernel(pos, rot, hit_r2, radii, tilt, use_grid, hits):
    n_batch, n_uav = pos.shape[0], pos.shape[1]
    cand = np.empty(n_uav, dtype=np.int64)
    start = np.zeros(4 * n_uav + 2, dtype=np.int64)
    items = np.empty(n_uav, dtype=np.int64)
    cell_of = np.empty(n_uav, dtype=np.int64)
    reach = math.sqrt(hit_r2)  # the largest pair's (the caller's)
    for b in range(n_batch):
        x0 = y0 = zlo = 0.0
        nx = ny = 1
        cell = 1.0
        if use_grid:
            x0, y0, nx, ny, cell, zlo = _columns(pos[b], start, items, cell_of,
                                                 CELL_REACH * reach)
        for i in range(n_uav):
            m = n_uav
            use_cand = False
            if use_grid:  # as in the downwash kernel, with a reach of hit_radius at any depth
                a_z = rot[b, i, 2, 2] if tilt else 1.0
                s_tilt = math.sqrt(max(0.0, 1.0 - a_z * a_z))
                if a_z > 1e-9:
                    d_max = max(((pos[b, i, 2] - zlo) + reach * s_tilt) / a_z, 0.0)
                    hx = rot[b, i, 0, 2] if tilt else 0.0
                    hy = rot[b, i, 1, 2] if tilt else 0.0
                    m = _cone_candidates(pos[b], i, hx, hy, a_z, s_tilt, d_max, reach,
                                         0.0, x0, y0, nx, ny, cell, start, items, cand)
                    use_cand = True
            for q in range(m):
                j = cand[q] if use_cand else q
                if j != i:
                    hits[b, i, j] = in_jet_of(pos, rot, b, i, j, pair_hit_r2(radii, i, j, hit_r2),
                                              tilt)


@numba.njit(cache=True, inline="always")
def in_jet_of(pos, rot, b, i, j, hit_r2, tilt):
    """Whether UAV j of episode b lies in UAV i's jet (the test of :func:`jet_hits`)."""
    ex = pos[b, j, 0] - pos[b, i, 0]
    ey = pos[b, j, 1] - pos[b, i, 1]
    ez = pos[b, j, 2] - pos[b, i, 2]
    if tilt:  # eq. 9 in UAV i's body frame
        dz = rot[b, i, 0, 2] * ex + rot[b, i, 1, 2] * ey + rot[b, i, 2, 2] * ez
        dx = rot[b, i, 0, 0] * ex + rot[b, i, 1, 0] * ey + rot[b, i, 2, 0] * ez
        dy = rot[b, i, 0, 1] * ex + rot[b, i, 1, 1] * ey + rot[b, i, 2, 1] * ez
    else:
        dx, dy, dz = ex, ey, ez
    return dz < 0.0 and dx * dx + dy * dy < hit_r2


def _check_shapes(pos, rot, thrust=None):
    if pos.ndim < 2 or pos.shape[-1] != 3:
        raise ValueError(f"pos has shape {pos.shape}: expected (..., N, 3)")
    lead = pos.shape[:-1]
    if rot.shape != lead + (3, 3):
        raise ValueError(f"rot has shape {rot.shape}: expected {lead + (3, 3)} to match pos")
    if thrust is not None and thrust.shape != lead:
        raise ValueError(f"thrust_per_mass has shape {thrust.shape}: expected {lead}")
    return lead, lead[-1], math.prod(lead[:-1])


def jet_hits(pos, rot, params: DownwashParams, search: str = "auto",
             vehicles: Sequence[str | Vehicle] | None = None) -> np.ndarray:
    """Which UAV lies in which jet, by the geometry of the hit test alone.

    Args:
        pos: ``(..., N, 3)`` positions, m.
        rot: ``(..., N, 3, 3)`` body->world rotations.
        params: Gives ``r_uav`` and whether jets follow attitude (``tilt``).
        search: ``"grid"``, ``"all_pairs"`` or ``"auto"``, as for :func:`downwash_effect`
            (the same answer either way).
        vehicles: One vehicle profile per UAV for a mixed fleet: the pair (i, j) is hit
            within ``r_i + r_j`` of the axis; ``None``: ``2 r_uav`` for every pair.

    Returns:
        ``(..., N, N)`` bool, ``[..., i, j]`` true when UAV j is in UAV i's jet: below it
        and less than ``2 r_uav`` (``r_i + r_j``) from its axis (where the ``"area"``
        overlap is > 0).
    """
    pos = np.asarray(pos, dtype=np.float64)
    rot = np.asarray(rot, dtype=np.float64)
    lead, n_uav, m = _check_shapes(pos, rot)
    radii, hit_r2 = hit_radii(params, n_uav, vehicles)
    hits = np.zeros((m, n_uav, n_uav), dtype=np.bool_)
    _jet_hits_kernel(np.ascontiguousarray(pos).reshape(m, n_uav, 3),
                     np.ascontiguousarray(rot).reshape(m, n_uav, 3, 3),
                     hit_r2, radii, params.tilt, _use_grid(search, n_uav), hits)
    return hits.reshape(lead + (n_uav,))


NO_RADII = np.zeros(0)  # a homogeneous fleet: every pair has the one radius given


def hit_radii(params: DownwashParams, n_uav: int, vehicles) -> tuple[np.ndarray, float]:
    """``(radii, hit_r2)`` for the hit kernels: no radii and ``hit_radius^2`` in a
    homogeneous fleet; else each UAV's ``r_uav`` and the largest pair's ``(2 r_max)^2``."""
    if vehicles is None:
        return NO_RADII, params.hit_radius**2
    radii = _fleet_cache(params, n_uav, tuple(vehicles))["radius"]
    return radii, (2.0 * float(radii.max(initial=0.0))) ** 2


def fleet_arrays(params: DownwashParams, n_uav: int,
                 vehicles: Sequence[str | Vehicle] | None = None) -> dict[str, np.ndarray]:
    """Per-UAV size, mass and jet constants, ``(N,)`` each.

    ``vehicles=None``: every UAV has the size and constants of ``params`` (a homogeneous
    fleet). Otherwise one profile per UAV: its ``r_uav``, mass, rotor and jet constants;
    the model's other constants come from ``params``.
    """
    if vehicles is None:
        profiles = None
    else:
        profiles = [get_vehicle(v) for v in vehicles]
        if len(profiles) != n_uav:
            raise ValueError(f"vehicles has {len(profiles)} entries: expected one per UAV "
                             f"({n_uav})")

    def column(own, of_vehicle):
        if profiles is None:
            return np.full(n_uav, own, dtype=np.float64)
        return np.array([of_vehicle(v) for v in profiles], dtype=np.float64)

    def exposed(v):
        return math.pi * v.r_uav**2 if params.a_exert is None else float(params.a_exert)

    return {
        "radius": column(params.r_uav, lambda v: v.r_uav),
        "mass": column(params.mass, lambda v: v.mass),
        "a_exert": column(params.exposed_area, exposed),
        "rotor_area": column(params.rotor_area, lambda v: math.pi * v.rotor_radius**2),
        "rotor_radius": column(params.rotor_radius, lambda v: v.rotor_radius),
        "eta": column(params.jet_efficiency, lambda v: v.jet_efficiency),
        "origin": column(params.jet_origin, lambda v: v.jet_origin),
    }


SEARCHES = ("auto", "grid", "all_pairs")
GRID_FROM = 64  # "auto" uses the grid from this many UAVs on


def _use_grid(search: str, n_uav: int) -> bool:
    if search not in SEARCHES:
        raise ValueError(f"search = {search!r}: must be one of {SEARCHES}")
    return search == "grid" or (search == "auto" and n_uav >= GRID_FROM)


def downwash_effect(pos, rot, thrust_per_mass, params: DownwashParams,
                    vehicles: Sequence[str | Vehicle] | None = None, search: str = "auto"):
    """Downwash acceleration on every UAV, summed over every jet that hits it.

    Args:
        pos: ``(..., N, 3)`` positions in the ENU world frame, m.
        rot: ``(..., N, 3, 3)`` body->world rotations ``R_IB``.
        thrust_per_mass: ``(..., N)`` collective thrust per unit mass ``T/m`` of each
            UAV (the thrust its rotors produce), m/s^2.
        params: Downwash model and options.
        vehicles: One vehicle profile (name or :class:`Vehicle`) per UAV for a mixed
            fleet; ``None``: all UAVs have the size and mass of ``params``.
        search: How pairs are found: ``"grid"`` (vertical columns: a jet reaches a
            bounded horizontal distance, so only nearby columns are searched),
            ``"all_pairs"``, or ``"auto"`` (the grid from ``GRID_FROM`` UAVs on). Both
            give the same result bit for bit: the grid only skips pairs the exact tests
            would reject, and visits the others in the same order. The peers' formulas
            (``gpd``, ``omnidrones``) always search all pairs.

    Returns:
        ``(lin_acc, ang_acc)``: world-frame linear acceleration ``(..., N, 3)`` in
        m/s^2 and roll/pitch angular acceleration ``(..., N, 2)`` in rad/s^2, per unit
        mass of the UAV that feels them.
    """
    pos = np.asarray(pos, dtype=np.float64)
    rot = np.asarray(rot, dtype=np.float64)
    thrust = np.asarray(thrust_per_mass, dtype=np.float64)
    lead, n_uav, m = _check_shapes(pos, rot, thrust)
    fleet = _fleet_cache(params, n_uav, None if vehicles is None else tuple(vehicles))
    lin = np.zeros((m, n_uav, 3))
    ang = np.zeros((m, n_uav, 2))
    args = (
        np.ascontiguousarray(pos).reshape(m, n_uav, 3),
        np.ascontiguousarray(rot).reshape(m, n_uav, 3, 3),
        np.ascontiguousarray(thrust).reshape(m, n_uav),
        fleet["radius"], fleet["mass"], fleet["a_exert"], fleet["rotor_area"],
        fleet["rotor_radius"], fleet["eta"], fleet["origin"],
        force_model_code(params), params.c_d, params.z_min, params.jet_spread,
        params.jet_cutoff, STACK_RULES.index(params.stack_rule), params.gpd_c1,
        params.gpd_c2, params.gpd_c3, params.omni_kr, params.omni_kz,
        params.tilt, params.torque, params.overlap == "area",
        params.torque_model == "vector", params.torque_sign == "paper", _GL_X, _GL_W,
        _use_grid(search, n_uav),
    )
    n_threads = get_threads()
    if n_threads > 1 and (m >= n_threads or n_uav >= THREADED_FROM):
        numba.set_num_threads(n_threads)
        _downwash_kernel_threads(*args, n_threads, lin, ang)
    else:
        _downwash_kernel(*args, lin, ang)
    return lin.reshape(lead + (3,)), ang.reshape(lead + (2,))


@functools.lru_cache(maxsize=64)
def _fleet_cache(params: DownwashParams, n_uav: int,
                 vehicles: tuple | None = None) -> dict[str, np.ndarray]:
    """:func:`fleet_arrays`, read-only, built once per model, fleet size and fleet."""
    arrays = fleet_arrays(params, n_uav, vehicles)
    for a in arrays.values():
        a.setflags(write=False)
    return arrays


def pair_reach(params: DownwashParams, source: str | Vehicle, victim: str | Vehicle,
               accel: float, thrust_per_mass: float) -> float:
    """Vertical gap (m) below a ``source`` UAV within which its centred jet pushes a
    ``victim`` of another vehicle harder than ``accel`` (m/s^2): :func:`jet_reach` for a
    pair of two profiles, found by bisection on this module's own kernel (two UAVs,
    level, the source at ``T/m = thrust_per_mass``, the victim's thrust irrelevant), so
    under every force model and with each profile's size, mass and jet constants as a
    mixed fleet flies them. 0 when even a 1 mm gap is weaker than ``accel``; at most
    50 m. The push falls with the gap (as :func:`jet_reach` assumes)."""
    if not (accel > 0 and thrust_per_mass >= 0):
        raise ValueError(f"accel = {accel!r} must be > 0 and thrust_per_mass = "
                         f"{thrust_per_mass!r} >= 0")
    vehicles = (source, victim)
    rot = np.broadcast_to(np.eye(3), (2, 3, 3))
    thrust = np.array([thrust_per_mass, 0.0])

    def push(gap: float) -> float:
        pos = np.array([[0.0, 0.0, gap], [0.0, 0.0, 0.0]])
        lin, _ = downwash_effect(pos, rot, thrust, params, vehicles=vehicles,
                                 search="all_pairs")
        return float(np.linalg.norm(lin[1]))

    lo, hi = 1e-3, 50.0
    if push(lo) <= accel:
        return 0.0
    if push(hi) > accel:
        return hi
    while hi - lo > 1e-6:  # about 26 kernel calls
        mid = 0.5 * (lo + hi)
        if push(mid) > accel:
            lo = mid
        else:
            hi = mid
    return lo


@functools.lru_cache(maxsize=64)
def pair_reach_table(params: DownwashParams, profiles: tuple[Vehicle, ...], accel: float,
                     thrust_per_mass: float) -> np.ndarray:
    """``(K, K)`` :func:`pair_reach` of every ordered pair of ``profiles`` (read-only):
    ``[a, b]`` how deep below a UAV of ``profiles[a]`` its jet pushes one of
    ``profiles[b]`` harder than ``accel``. Bisected once per model, fleet and limits,
    however many configs ask (a mixed fleet's pair columns, its sized shapes and whether
    its downwash is strong all read it)."""
    table = np.array([[pair_reach(params, a, b, accel, thrust_per_mass) for b in profiles]
                      for a in profiles], dtype=np.float64).reshape(len(profiles),
                                                                    len(profiles))
    table.setflags(write=False)
    return table
