"""Slow, obviously-correct reference versions of the fast kernels (the test oracle)."""

import numpy as np


def neighbours_brute_force(x: np.ndarray, radius: float) -> list[set[int]]:
    """All j != i with |x_j - x_i| < radius, by checking every pair."""
    n = x.shape[0]
    d2 = ((x[:, None, :] - x[None, :, :]) ** 2).sum(-1)
    return [set(np.nonzero((d2[i] < radius * radius) & (np.arange(n) != i))[0].tolist())
            for i in range(n)]


def densities_pairwise(x: np.ndarray, radius: float, rest: float, k: float, kn: float):
    """rho_i = sum_j q^2, rho_near_i = sum_j q^3 with q = 1 - d/r over all pairs j != i."""
    n = x.shape[0]
    rho = np.zeros(n)
    rhon = np.zeros(n)
    for i in range(n):
        for j in range(n):
            if i == j:
                continue
            d = np.hypot(*(x[j] - x[i]))
            if d < radius:
                q = 1.0 - d / radius
                rho[i] += q * q
                rhon[i] += q ** 3
    return rho, rhon, k * (rho - rest), kn * rhon


def spiky_value(r: np.ndarray, h: float) -> np.ndarray:
    """Mueller 2003 spiky kernel in 2D with radius R = 2h: 10 / (pi R^5) (R - r)^3
    (its gradient is what the poly6_spiky kernel uses for pressure)."""
    big_r = 2.0 * h
    return np.where(r < big_r, 10.0 / (np.pi * big_r**5) * (big_r - r) ** 3, 0.0)


def summation_density(x: np.ndarray, xw: np.ndarray, mass: float, w_of_r) -> np.ndarray:
    """rho_i = m sum_j W(|x_i - x_j|) over every fluid and wall particle (self included)."""
    pts = np.concatenate([x, xw])
    d = np.sqrt(((x[:, None, :] - pts[None, :, :]) ** 2).sum(-1))
    return mass * w_of_r(d.ravel()).reshape(d.shape).sum(1)


# ---------------------------------------------------------------------------------------
# Oracles for issue 15 point 7 (tests/unit/test_naive_oracles.py). Written from the
# equations in docs/models/ddr.md and docs/models/wcsph.md, all pairs at once (N x N numpy
# arrays, float64), with no neighbour grid, no lanes and no branch-free tricks.
# ---------------------------------------------------------------------------------------


def _pair_geometry(xa: np.ndarray, xb: np.ndarray):
    """diff[i, j] = xb[j] - xa[i] and the distances |diff[i, j]|."""
    diff = xb[None, :, :] - xa[:, None, :]
    return diff, np.sqrt((diff ** 2).sum(-1))


def ddr_displacements(x, v, *, radius, rest_density, stiffness, near_stiffness, gravity,
                      wall_response, width, height, dt, sigma=0.0, beta=0.0,
                      coincident_dirs=None, coincident_fraction=1e-6):
    """The pending displacement D of every particle of the thesis model (docs/models/ddr.md,
    "One step", steps 4-8), particles in id order (id = row), v = position change per
    sub-step. Returns (D, scale, rho, rho_near, P, P_near); scale[i] is the sum of the
    magnitudes of every term that enters D_i (the size against which rounding is judged).

        q = 1 - d/r for d < r;  rho = sum q^2;  rho_near = sum q^3
        P = k (rho - rho0);     P_near = kn rho_near
        D_i = (0, -G dt^2)
              + walls: (0 - x) c_w dt^2 if x < 0, (W - x) c_w dt^2 if x > W (same for y, H)
              - dt^2 sum_j [q (P_i + P_j) + q^2 (Pn_i + Pn_j)] e_ij,   e_ij = (x_j - x_i)/d
              - dt^2 sum_j 1/2 q (sigma u + beta u^2) e_ij,  u = (v_i - v_j).e_ij / dt > 0

    A pair closer than coincident_fraction * r takes the direction
    coincident_dirs[((min id * 73856093) xor (max id * 19349663)) mod len], negated for the
    larger id, and only the pressure terms.
    """
    x = np.asarray(x, np.float64)
    v = np.asarray(v, np.float64)
    n = len(x)
    diff, d = _pair_geometry(x, x)
    other = ~np.eye(n, dtype=bool)
    within = other & (d < radius)
    q = np.where(within, 1.0 - d / radius, 0.0)
    rho = (q ** 2).sum(1)
    rho_near = (q ** 3).sum(1)
    P = stiffness * (rho - rest_density)
    Pn = near_stiffness * rho_near

    coincident = other & (d <= coincident_fraction * radius)
    regular = within & ~coincident
    e = np.zeros_like(diff)
    e[regular] = diff[regular] / d[regular][:, None]
    if coincident.any():
        ii, jj = np.nonzero(coincident)
        lo, hi = np.minimum(ii, jj), np.maximum(ii, jj)
        slot = ((lo * 73856093) ^ (hi * 19349663)) % len(coincident_dirs)
        sign = np.where(ii > jj, -1.0, 1.0)
        e[ii, jj] = sign[:, None] * np.asarray(coincident_dirs, np.float64)[slot]

    pressure = q * (P[:, None] + P[None, :]) + q ** 2 * (Pn[:, None] + Pn[None, :])
    # what rounding in P = k (rho - rho0) can amount to: k (rho + rho0) per particle
    p_size = (q * (np.abs(P)[:, None] + np.abs(P)[None, :]
                   + stiffness * (rho[:, None] + rho[None, :] + 2 * rest_density))
              + q ** 2 * (np.abs(Pn)[:, None] + np.abs(Pn)[None, :]))
    viscous = np.zeros((n, n))
    if sigma > 0 or beta > 0:
        u = ((v[:, None, :] - v[None, :, :]) * e).sum(-1) / dt
        u = np.where(regular & (u > 0), u, 0.0)
        viscous = 0.5 * q * (sigma * u + beta * u * u)
    pull = -dt * dt * ((pressure + viscous)[:, :, None] * e).sum(1)

    walls = np.zeros((n, 2))
    for axis, top in ((0, width), (1, height)):
        below = x[:, axis] < 0
        above = x[:, axis] > top
        walls[below, axis] = (0.0 - x[below, axis]) * wall_response * dt * dt
        walls[above, axis] = (top - x[above, axis]) * wall_response * dt * dt
    D = pull + walls
    D[:, 1] -= gravity * dt * dt
    scale = (gravity * dt * dt + np.abs(walls).sum(1)
             + dt * dt * ((p_size + viscous) * np.abs(e).sum(-1)).sum(1))
    return D, scale, rho, rho_near, P, Pn


def ddr_external(x, v, D, *, rects, circles, pointers, obstacle_response, dt):
    """docs/models/ddr.md "Obstacles" and "Pointer interactions", added to a copy of D.

    rects: [x0, y0, x1, y1] rows; circles: [cx, cy, R] rows; pointers: (kind, a, R, s) with
    the centre a already at the current time. Rectangle: a particle strictly inside is pushed
    through the side it came in by, judged from x - v (top, bottom, left, right, in that
    order), or through the nearest side when it was inside already. Circle: radially out to
    the circle, straight up from the exact centre. attract D -= (x - a) s dt^2, repel +=,
    for |x - a| < R."""
    D = np.array(D, np.float64)
    c = obstacle_response * dt * dt
    for i, (p, vel) in enumerate(zip(np.asarray(x, np.float64), np.asarray(v, np.float64))):
        for x0, y0, x1, y1 in rects:
            if not (x0 < p[0] < x1 and y0 < p[1] < y1):
                continue
            before = p - vel
            if before[1] >= y1:
                side = "top"
            elif before[1] <= y0:
                side = "bottom"
            elif before[0] <= x0:
                side = "left"
            elif before[0] >= x1:
                side = "right"
            else:
                gaps = {"top": y1 - p[1], "bottom": p[1] - y0, "left": p[0] - x0,
                        "right": x1 - p[0]}
                side = min(gaps, key=gaps.get)  # dict order = the documented tie order
            target = {"top": (p[0], y1), "bottom": (p[0], y0), "left": (x0, p[1]),
                      "right": (x1, p[1])}[side]
            D[i] += (np.array(target) - p) * c
        for cx, cy, rad in circles:
            off = p - (cx, cy)
            dist = np.hypot(*off)
            if dist < rad:
                if dist > 0:
                    D[i] += ((cx, cy) + rad * off / dist - p) * c
                else:
                    D[i] += (0.0, rad * c)
        for kind, centre, rad, s in pointers:
            off = p - np.asarray(centre, np.float64)
            if np.hypot(*off) < rad:
                D[i] += (1.0 if kind == "repel" else -1.0) * off * s * dt * dt
    return D


# --- WCSPH (docs/models/wcsph.md) -------------------------------------------------------

def sph_kernel(name: str, h: float):
    """(W(r), dW/dr (r), support) of a 2D kernel, from the table of docs/models/wcsph.md.
    poly6_spiky: W is poly6 (density), dW/dr is the spiky kernel's (pressure gradient)."""
    pi = np.pi
    if name == "wendland":
        s = 7.0 / (4.0 * pi * h * h)

        def w(r):
            q = r / h
            return np.where(q < 2, s * (1 - q / 2) ** 4 * (2 * q + 1), 0.0)

        def dw(r):
            q = r / h
            return np.where(q < 2, -5.0 * s * q * (1 - q / 2) ** 3 / h, 0.0)

        return w, dw, 2 * h
    if name == "cubic":
        s = 10.0 / (7.0 * pi * h * h)

        def w(r):
            q = r / h
            return np.where(q < 1, s * (1 - 1.5 * q ** 2 + 0.75 * q ** 3),
                            np.where(q < 2, s / 4 * (2 - q) ** 3, 0.0))

        def dw(r):  # d/dr of the two pieces above
            q = r / h
            return np.where(q < 1, s * (-3.0 * q + 2.25 * q ** 2) / h,
                            np.where(q < 2, -0.75 * s * (2 - q) ** 2 / h, 0.0))

        return w, dw, 2 * h
    if name == "gaussian":
        s = 1.0 / (pi * h * h * (1 - 10 * np.exp(-9.0)))

        def w(r):
            q = r / h
            return np.where(q < 3, s * (np.exp(-q ** 2) - np.exp(-9.0)), 0.0)

        def dw(r):
            q = r / h
            return np.where(q < 3, -2.0 * s * q * np.exp(-q ** 2) / h, 0.0)

        return w, dw, 3 * h
    if name == "quintic":  # Morris 1996, the three pieces written out
        s = 7.0 / (478.0 * pi * h * h)

        def w(r):
            q = r / h
            return np.where(q < 1, s * ((3 - q) ** 5 - 6 * (2 - q) ** 5 + 15 * (1 - q) ** 5),
                            np.where(q < 2, s * ((3 - q) ** 5 - 6 * (2 - q) ** 5),
                                     np.where(q < 3, s * (3 - q) ** 5, 0.0)))

        def dw(r):
            q = r / h
            c = -5.0 * s / h
            return np.where(q < 1, c * ((3 - q) ** 4 - 6 * (2 - q) ** 4 + 15 * (1 - q) ** 4),
                            np.where(q < 2, c * ((3 - q) ** 4 - 6 * (2 - q) ** 4),
                                     np.where(q < 3, c * (3 - q) ** 4, 0.0)))

        return w, dw, 3 * h
    if name == "poly6_spiky":
        big_r = 2.0 * h

        def w(r):
            return np.where(r < big_r, 4.0 / (pi * big_r ** 8) * (big_r ** 2 - r ** 2) ** 3, 0.0)

        def dw(r):
            return np.where(r < big_r, -30.0 / (pi * big_r ** 5) * (big_r - r) ** 2, 0.0)

        return w, dw, big_r
    raise ValueError(name)


def ramped_gravity(g, t: float, ramp: float) -> np.ndarray:
    """g(t) = g (1 - cos(pi t / T)) / 2 for t < T, g afterwards (docs/models/wcsph.md
    "Gravity ramp": (1 + sin(pi (t/T - 1/2))) / 2 is the same function)."""
    g = np.asarray(g, np.float64)
    if ramp > 0 and t < ramp:
        return g * 0.5 * (1.0 - np.cos(np.pi * t / ramp))
    return g


def tait_pressure(rho, rho0: float, c0: float, gamma: float, clamp: bool) -> np.ndarray:
    """p = B ((rho/rho0)^gamma - 1), B = rho0 c0^2 / gamma; max(p, 0) when clamped."""
    p = rho0 * c0 ** 2 / gamma * ((np.asarray(rho) / rho0) ** gamma - 1.0)
    return np.maximum(p, 0.0) if clamp else p


def wcsph_state(x, v, xw, *, kernel, h, mass, rho0, c0, gamma, alpha, g, t=0.0, ramp=0.0,
                clamp=True, nu=0.0, vw=None, aw=(0.0, 0.0), no_slip=False):
    """One evaluation of docs/models/wcsph.md "One time step", steps 3-6, all pairs:
    fluid x, v (id order), wall particles xw with velocities vw (None: at rest) and the
    tank's acceleration aw; nu the laminar viscosity (Morris 1997), fluid pairs and, with
    no_slip, wall pairs at 2 vw - the Shepard fluid velocity (Adami 2012). Returns a dict
    with rho, p (fluid), rho_w, p_w, u_w (walls), a (accelerations) and a_scale (per
    particle: |g| + the sum of the magnitudes of the pair terms, the size against which
    rounding is judged)."""
    x = np.asarray(x, np.float64)
    v = np.asarray(v, np.float64)
    xw = np.asarray(xw, np.float64).reshape(-1, 2)
    w, dw, support = sph_kernel(kernel, h)
    b = rho0 * c0 ** 2 / gamma
    g_t = ramped_gravity(g, t, ramp)

    # 3. summation density over fluid and walls, the particle itself included
    _, d_ff = _pair_geometry(x, x)
    _, d_fw = _pair_geometry(x, xw)
    rho = mass * (w(d_ff).sum(1) + w(d_fw).sum(1))
    # 4. Tait
    p = tait_pressure(rho, rho0, c0, gamma, clamp)

    # 5. wall pressure (Adami 2012 eq. 27, walls at rest): from the fluid within the support
    _, d_wf = _pair_geometry(xw, x)
    w_wf = np.where(d_wf < support, w(d_wf), 0.0)
    r_wf = xw[:, None, :] - x[None, :, :]  # x_w - x_f
    sum_w = w_wf.sum(1)
    hydro = (rho[None, :, None] * r_wf * w_wf[:, :, None]).sum(1) @ (g_t - np.asarray(aw))
    with np.errstate(invalid="ignore", divide="ignore"):
        p_w = np.where(sum_w > 0, ((w_wf * p[None, :]).sum(1) + hydro) / sum_w, 0.0)
    if clamp:
        p_w = np.maximum(p_w, 0.0)
    rho_w = np.where(sum_w > 0, rho0 * (p_w / b + 1.0) ** (1.0 / gamma), rho0)

    vw = np.zeros_like(xw) if vw is None else np.asarray(vw, np.float64)
    with np.errstate(invalid="ignore", divide="ignore"):
        shepard = (w_wf[:, :, None] * v[None, :, :]).sum(1) / sum_w[:, None]
    u_w = np.where(sum_w[:, None] > 0, 2.0 * vw - shepard, vw)

    # 6. momentum equation over fluid and wall neighbours (walls: mass m, v = vw)
    xj = np.concatenate([x, xw])
    vj = np.concatenate([v, vw])
    rho_j = np.concatenate([rho, rho_w])
    p_j = np.concatenate([p, p_w])
    x_ij = x[:, None, :] - xj[None, :, :]
    v_ij = v[:, None, :] - vj[None, :, :]
    r_ij = np.sqrt((x_ij ** 2).sum(-1))
    not_self = r_ij > 0
    safe_r = np.where(not_self, r_ij, 1.0)
    grad = np.where(not_self, dw(r_ij) / safe_r, 0.0)[:, :, None] * x_ij  # grad_i W_ij
    pressure_term = (p / rho ** 2)[:, None] + (p_j / rho_j ** 2)[None, :]
    vx = (v_ij * x_ij).sum(-1)
    mu = h * vx / (r_ij ** 2 + 0.01 * h * h)
    rho_mean = 0.5 * (rho[:, None] + rho_j[None, :])
    visc = np.where(vx < 0, -alpha * c0 * mu / rho_mean, 0.0)
    a = g_t[None, :] - mass * ((pressure_term + visc)[:, :, None] * grad).sum(1)
    if nu > 0:
        # Morris 1997: m nu (rho_i + rho_j) / (rho_i rho_j) F r^2 / (r^2 + 0.01 h^2) (v_i - u_j)
        uj = np.concatenate([v, u_w]) if no_slip else vj
        lam = nu * (rho[:, None] + rho_j[None, :]) / (rho[:, None] * rho_j[None, :])
        f = np.where(not_self, dw(r_ij) / safe_r, 0.0)
        lam = lam * f * r_ij**2 / (r_ij**2 + 0.01 * h * h)
        if not no_slip:
            lam[:, len(x):] = 0.0
        lam_term = lam[:, :, None] * (v[:, None, :] - uj[None, :, :])
        a = a + mass * lam_term.sum(1)
    # rounding in p = B((rho/rho0)^gamma - 1) is of the size of B gamma eps, whatever p is
    size = (np.abs(pressure_term) + b * gamma * (1 / rho ** 2)[:, None]
            + b * gamma * (1 / rho_j ** 2)[None, :] + np.abs(visc))
    a_scale = np.hypot(*g_t) + mass * (size * np.abs(grad).sum(-1)).sum(1)
    if nu > 0:
        a_scale = a_scale + mass * np.abs(lam_term).sum((1, 2))
    return {"rho": rho, "p": p, "rho_w": rho_w, "p_w": p_w, "u_w": u_w, "a": a,
            "a_scale": a_scale, "g": g_t}


# time-step limiter codes of docs/models/wcsph.md "The time step" (observable dt_limit)
DT_CFL, DT_FORCE, DT_VISCOUS, DT_FIXED = 0, 1, 2, 3


def wcsph_time_step(v, a, *, h, c0, cfl, alpha, dt_fixed=None):
    """(dt, limiter): the fixed dt if given, else the smallest of
    cfl h / (c0 + |v|max), cfl sqrt(h / |a|max) (only when some |a| > 0) and
    h / (alpha c0) (only when alpha > 0); ties go to the earlier condition in that list."""
    if dt_fixed:
        return dt_fixed, DT_FIXED
    v_max = max(np.hypot(vx, vy) for vx, vy in np.asarray(v, np.float64))
    a_max = max(np.hypot(ax, ay) for ax, ay in np.asarray(a, np.float64))
    options = [(cfl * h / (c0 + v_max), DT_CFL)]
    if a_max > 0:
        options.append((cfl * np.sqrt(h / a_max), DT_FORCE))
    if alpha > 0:
        options.append((h / (alpha * c0), DT_VISCOUS))
    best = options[0]
    for opt in options[1:]:
        if opt[0] < best[0]:
            best = opt
    return best


def wcsph_shift(x, rho, xw, rho_w, *, kernel, h, mass, dx, d_coef, tensile, cap,
                lambda_surface=0.4, lambda_interior=0.75):
    """Particle shifting of docs/models/wcsph.md "Particle shifting", all pairs: fluid x,
    rho; walls xw, rho_w; D = d_coef. Returns (shift after the free-surface rule and the cap,
    the raw shift, <grad rho>, lambda)."""
    x = np.asarray(x, np.float64)
    xw = np.asarray(xw, np.float64).reshape(-1, 2)
    w, dw, support = sph_kernel(kernel, h)
    n = len(x)
    xj = np.concatenate([x, xw])
    vol = mass / np.concatenate([rho, rho_w])
    x_ij = x[:, None, :] - xj[None, :, :]
    r = np.sqrt((x_ij ** 2).sum(-1))
    safe = np.where(r > 0, r, 1.0)
    f = np.where(r > 0, dw(r) / safe, 0.0)  # dW/dr / r
    grad = (vol[None, :] * f)[:, :, None] * x_ij  # V_j grad_i W_ij
    tens = 1.0 + tensile * (w(r) / w(np.array(dx))) ** 4
    raw = -d_coef * (tens[:, :, None] * grad).sum(1)
    b = -(grad[:, :, :, None] * x_ij[:, :, None, :]).sum(1)  # sum_j V_j x_ji (x) grad_i W_ij
    lam = np.array([np.linalg.eigvalsh(0.5 * (m + m.T))[0] for m in b])
    gf = grad[:, :n]
    grad_rho = ((rho[None, :] - rho[:, None])[:, :, None] * gf).sum(1)
    near_f = r[:, :n] < support
    walls = (r[:, n:] < support).sum(1)
    out = raw.copy()
    for i in range(n):
        low = lam[near_f[i]].min()
        g_lam = ((lam - lam[i])[:, None] * gf[i]).sum(0)
        if lam[i] < lambda_surface or (low <= lambda_interior and walls[i] > 0):
            out[i] = 0.0
        elif low <= lambda_interior and g_lam @ g_lam > 0:
            out[i] = raw[i] - (raw[i] @ g_lam) / (g_lam @ g_lam) * g_lam
        size = np.hypot(*out[i])
        if size > cap:
            out[i] *= cap / size
    return out, raw, grad_rho, lam
