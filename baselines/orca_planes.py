"""ORCA half-spaces from the truncated velocity obstacle, for spheres and cylinders.

For agent A and neighbour B: ``p = pos_B - pos_A``, ``v = vel_A - vel_B``. The velocity
obstacle truncated at ``tau`` is ``VO = {v : t v in p + D for some t in (0, tau]}``, D the
pair's combined shape centred at the origin. ORCA finds the point ``z`` of VO's boundary
nearest ``v``, with ``u = z - v`` and the outward normal ``n`` there, and gives A the
half-space ``(x - (vel_A + u / 2)) . n >= 0``. docs/ORCA.md derives both constructions.
"""

from __future__ import annotations

import math

import numba
import numpy as np

_K_BETA = 24  # samples of the normal's elevation in the cylinder search
_GOLDEN = 0.6180339887498949
_REFINE = 28


@numba.njit(cache=True)
def sphere_plane(px, py, pz, vx, vy, vz, radius, inv_tau, inv_dt, ax, ay, az, q, n, k):
    """Row ``k`` of ``q, n``: the plane of a pair of spheres (combined radius ``radius``),
    as RVO2-3D builds it, with its unguarded head-on NaN case guarded."""
    d2 = px * px + py * py + pz * pz
    r2 = radius * radius
    if d2 > r2:
        wx, wy, wz = vx - px * inv_tau, vy - py * inv_tau, vz - pz * inv_tau
        wl2 = wx * wx + wy * wy + wz * wz
        dot = wx * px + wy * py + wz * pz
        if dot < 0.0 and dot * dot > r2 * wl2:
            # nearest boundary point on the cutoff sphere (centre p/tau, radius R/tau)
            wl = math.sqrt(wl2)
            nx, ny, nz = wx / wl, wy / wl, wz / wl
            c = radius * inv_tau - wl
        else:
            # nearest boundary point on the cone, via the sphere t p of radius t R
            cx = py * vz - pz * vy
            cy = pz * vx - px * vz
            cz = px * vy - py * vx
            b = px * vx + py * vy + pz * vz
            cc = vx * vx + vy * vy + vz * vz - (cx * cx + cy * cy + cz * cz) / (d2 - r2)
            disc = max(b * b - d2 * cc, 0.0)  # guard: cancellation can make it < 0
            t = (b + math.sqrt(disc)) / d2
            wwx, wwy, wwz = vx - t * px, vy - t * py, vz - t * pz
            wwl = math.sqrt(wwx * wwx + wwy * wwy + wwz * wwz)
            if wwl > 1e-12:
                nx, ny, nz = wwx / wwl, wwy / wwl, wwz / wwl
            else:
                # v exactly along p (head on): every direction normal to p is nearest;
                # take the horizontal one (or x when p is vertical) instead of NaN.
                nx, ny, nz = _perpendicular(px, py, pz)
            c = radius * t - wwl
    else:
        # already overlapping: leave the overlap within one time step
        wx, wy, wz = vx - px * inv_dt, vy - py * inv_dt, vz - pz * inv_dt
        wl = math.sqrt(wx * wx + wy * wy + wz * wz)
        if wl > 1e-12:
            nx, ny, nz = wx / wl, wy / wl, wz / wl
        else:
            dl = math.sqrt(d2)
            if dl > 1e-12:
                nx, ny, nz = -px / dl, -py / dl, -pz / dl
            else:
                nx, ny, nz = 1.0, 0.0, 0.0
        c = radius * inv_dt - wl
    q[k, 0] = ax + 0.5 * c * nx
    q[k, 1] = ay + 0.5 * c * ny
    q[k, 2] = az + 0.5 * c * nz
    n[k, 0], n[k, 1], n[k, 2] = nx, ny, nz


@numba.njit(cache=True, inline="always")
def _perpendicular(px, py, pz):
    h = math.sqrt(px * px + py * py)
    if h > 1e-12:
        return -py / h, px / h, 0.0
    return 1.0, 0.0, 0.0


@numba.njit(cache=True, inline="always")
def _best_azimuth(wl, rho, wx, wy, px, py, ux, uy, dirx, diry, proj, side, cb, constrained):
    """Max of ``e . w_h`` over horizontal unit vectors e with ``e . p_h <= cb``.

    What does not depend on the elevation is computed once per pair by the caller
    (:func:`_pair_parts`): ``wl = |w_h|``, ``rho = |p_h|``, ``(ux, uy) = p_h / rho``,
    ``(dirx, diry) = w_h / wl``, ``proj`` the cosine between them, ``side`` the way
    from p_h to w_h; each is the same expression, so the same value, as when it was
    computed at every elevation.

    Returns (value, ex, ey, feasible)."""
    if not constrained or rho <= cb:
        if wl > 1e-15:
            return wl, dirx, diry, True
        if rho > 1e-15:
            return 0.0, -px / rho, -py / rho, True
        return 0.0, 1.0, 0.0, True
    if -rho > cb:
        return 0.0, 0.0, 0.0, False
    cos0 = cb / rho  # feasible: angle from p_h of at least acos(cos0)
    if wl <= 1e-15:
        return 0.0, -ux, -uy, True
    if proj <= cos0:
        return wl, dirx, diry, True
    sin0 = math.sqrt(max(0.0, 1.0 - cos0 * cos0))
    ex = ux * cos0 - side * uy * sin0
    ey = uy * cos0 + side * ux * sin0
    return ex * wx + ey * wy, ex, ey, True


@numba.njit(cache=True, inline="always")
def _pair_parts(wx, wy, px, py):
    """The parts of :func:`_best_azimuth` that do not depend on the elevation."""
    wl = math.sqrt(wx * wx + wy * wy)
    rho = math.sqrt(px * px + py * py)
    ux = uy = dirx = diry = proj = 0.0
    side = 1.0
    if rho > 0.0:
        ux, uy = px / rho, py / rho
        side = 1.0 if ux * wy - uy * wx >= 0.0 else -1.0  # rotate p_h toward w_h
    if wl > 1e-15:
        dirx, diry = wx / wl, wy / wl
        proj = (wx * ux + wy * uy) / wl
    return wl, rho, ux, uy, dirx, diry, proj, side


@numba.njit(cache=True, inline="always")
def _cyl_value(c, s, parts, pair):
    """Max over azimuth of ``L(n) = n.w - (R |n_h| + H |n_z|) inv`` at the elevation
    whose cosine and sine are ``c`` and ``s``, subject to ``h_P(n) = n.p + R |n_h| +
    H |n_z| <= 0`` when constrained; ``pair = (wx, wy, wz, px, py, pz, R, H, inv,
    constrained)``, ``parts`` its :func:`_pair_parts`."""
    wx, wy, wz, px, py, pz, radius, half_h, inv, constrained = pair
    if c <= 1e-12:  # a pole: n = (0, 0, sign)
        sg = 1.0 if s > 0 else -1.0
        if constrained and sg * pz + half_h > 0.0:
            return -math.inf, 0.0, 0.0, sg
        return sg * wz - half_h * inv, 0.0, 0.0, sg
    cb = -(s * pz + radius * c + half_h * abs(s)) / c
    wl, rho, ux, uy, dirx, diry, proj, side = parts
    val, ex, ey, ok = _best_azimuth(wl, rho, wx, wy, px, py, ux, uy, dirx, diry, proj, side,
                                    cb, constrained)
    if not ok:
        return -math.inf, 0.0, 0.0, 0.0
    return c * val + s * wz - (radius * c + half_h * abs(s)) * inv, c * ex, c * ey, s


@numba.njit(cache=True)
def _sample_angles():
    """``cos`` and ``sin`` of the fixed elevations (the poles, 0, and the samples of each
    half), computed once, by the same compiled ``cos`` and ``sin``."""
    step = math.pi / _K_BETA
    out = np.empty((3 + _K_BETA, 2))
    fixed = (-0.5 * math.pi, 0.0, 0.5 * math.pi)
    for q in range(3):
        out[q, 0], out[q, 1] = math.cos(fixed[q]), math.sin(fixed[q])
    for half in range(2):
        for k in range(_K_BETA // 2):
            beta = (-0.5 * math.pi if half == 0 else 0.0) + (k + 0.5) * step
            out[3 + half * (_K_BETA // 2) + k, 0] = math.cos(beta)
            out[3 + half * (_K_BETA // 2) + k, 1] = math.sin(beta)
    return out


_ANGLES = _sample_angles()


@numba.njit(cache=True)
def cylinder_signed_distance(px, py, pz, vx, vy, vz, radius, half_h, inv, constrained):
    """Signed distance from ``v`` to the truncated VO of an upright cylinder, and the
    outward normal of its nearest boundary point.

    Uses the support function: for a convex set C, ``sd(v) = max_n (n.v - h_C(n))`` over
    unit n, positive outside and minus the depth inside, maximised by the outward normal.
    For ``VO = {l x : x in P, l >= 1/tau}`` with ``P = p + D``, ``h_VO(n) = h_P(n) / tau``
    where ``h_P(n) <= 0`` and infinite elsewhere (``constrained``); when the pair already
    overlaps the body ``P / dt`` is used, with no constraint.

    Returns (sd, nx, ny, nz).
    """
    wx, wy, wz = vx - px * inv, vy - py * inv, vz - pz * inv
    parts = _pair_parts(wx, wy, px, py)
    pair = (wx, wy, wz, px, py, pz, radius, half_h, inv, constrained)
    angles = _ANGLES
    best = -math.inf
    bn = (0.0, 0.0, 1.0)
    # poles and the horizontal normals (the flanks and the side) are candidates as such
    for q in range(3):
        val, nx, ny, nz = _cyl_value(angles[q, 0], angles[q, 1], parts, pair)
        if val > best:
            best, bn = val, (nx, ny, nz)
    step = math.pi / _K_BETA
    # sample the open elevation range, then refine the best sample of each half
    for half in range(2):
        hb, hv = 0.0, -math.inf
        for k in range(_K_BETA // 2):
            beta = (-0.5 * math.pi if half == 0 else 0.0) + (k + 0.5) * step
            row = 3 + half * (_K_BETA // 2) + k
            val, nx, ny, nz = _cyl_value(angles[row, 0], angles[row, 1], parts, pair)
            if val > hv:
                hv, hb = val, beta
        if hv == -math.inf:
            continue
        lo = max(hb - step, -0.5 * math.pi)
        hi = min(hb + step, 0.5 * math.pi)
        a = hi - _GOLDEN * (hi - lo)
        b = lo + _GOLDEN * (hi - lo)
        fa = _cyl_value(math.cos(a), math.sin(a), parts, pair)[0]
        fb = _cyl_value(math.cos(b), math.sin(b), parts, pair)[0]
        for _ in range(_REFINE):
            if fa >= fb:
                hi, b, fb = b, a, fa
                a = hi - _GOLDEN * (hi - lo)
                fa = _cyl_value(math.cos(a), math.sin(a), parts, pair)[0]
            else:
                lo, a, fa = a, b, fb
                b = lo + _GOLDEN * (hi - lo)
                fb = _cyl_value(math.cos(b), math.sin(b), parts, pair)[0]
        for beta in (a, b, hb):
            val, nx, ny, nz = _cyl_value(math.cos(beta), math.sin(beta), parts, pair)
            if val > best:
                best, bn = val, (nx, ny, nz)
    return best, bn[0], bn[1], bn[2]


@numba.njit(cache=True)
def cylinder_plane(px, py, pz, vx, vy, vz, radius, half_h, inv_tau, inv_dt, ax, ay, az, q, n,
                   k):
    """Row ``k`` of ``q, n``: the plane of a pair of upright cylinders (combined radius
    ``radius``, combined half-height ``half_h``)."""
    overlapping = px * px + py * py < radius * radius and abs(pz) < half_h
    if overlapping:
        sd, nx, ny, nz = cylinder_signed_distance(px, py, pz, vx, vy, vz, radius, half_h,
                                                  inv_dt, False)
    else:
        sd, nx, ny, nz = cylinder_signed_distance(px, py, pz, vx, vy, vz, radius, half_h,
                                                  inv_tau, True)
    # u = z - v = -sd n
    q[k, 0] = ax - 0.5 * sd * nx
    q[k, 1] = ay - 0.5 * sd * ny
    q[k, 2] = az - 0.5 * sd * nz
    n[k, 0], n[k, 1], n[k, 2] = nx, ny, nz
