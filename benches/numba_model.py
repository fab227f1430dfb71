"""A numba port of tillvib's nonlinear implement model (docs/model.md §2.2-2.3) and a
parallel fixed-step RK4 over it, as a user would write the baseline for
``benches/compare.py``.

- :func:`evaluate` is exactly what the Rust ``Implement::evaluate``
  (``crates/tillvib/src/mechanism/dynamics.rs`` and ``kinematics.rs``) computes, in the
  same operation order: exact kinematics of the hitch link and body, gravity at E, the
  hitch torque, the unilateral roller contact F = max(0, k max(δ, 0)^p + c δ̇) for
  δ > 0 (else 0), rolling resistance, the working-body force, and q̈ = M⁻¹(Q − h) for a
  pin hitch (2 DOF) or M = m l_ab² for a parallelogram hitch (1 DOF).
- :func:`params_of` builds its parameters from ``Implement.to_dict()`` plus the
  quantities ``params.rs`` derives once (weight, m_phi, m_gamma, h_w_ref, which rollers
  have a linear contact).
- :func:`check_against_tillvib` compares :func:`evaluate` with
  ``Implement.accelerations`` at random states.
- :func:`rk4_nonlinear` integrates many runs in parallel (``prange``) with the
  nonlinear integrators' input of ``engine/track.rs`` (each stage at its own time: the
  cubic through the heights at t_{n−1} … t_{n+2}, a point's height the cubic through the
  four samples around it) and the RK4 step of ``engine/rk4.rs``, streaming the per-run
  statistics of ``engine/stats.rs`` (the mean square by the trapezoid rule; no per-step
  allocation).
"""

from __future__ import annotations

import math
import types
from typing import NamedTuple

import numba
import numpy as np

G = 9.81  # crate::G

# Columns of the per-run statistics written by rk4_nonlinear.
STAT_COLUMNS = (
    "count",
    "sum",
    "sum_sq",
    "max_abs",
    "exceed",
    "lifted0",
    "lifted1",
    "liftoffs0",
    "liftoffs1",
    "min_force0",
    "min_force1",
    "force_sq0",
    "force_sq1",
    "diverged_at",
    "first_sq",
    "last_sq",  # first step whose state was not finite, -1 if none
)
_NSTAT = len(STAT_COLUMNS)


class Params(NamedTuple):
    """Everything ``Implement::evaluate`` reads: the parameters and their derived values."""

    pin: bool
    h_a: float
    l_ab: float
    phi0: float
    m: float
    e_x: float
    e_z: float
    w_x: float
    w_z: float
    o_x: float
    o_z: float
    o_r: float
    o_k: float
    o_c: float
    o_p: float
    o_f: float
    o_lin: bool
    o1_x: float
    o1_z: float
    o1_r: float
    o1_k: float
    o1_c: float
    o1_p: float
    o1_f: float
    o1_lin: bool
    c3: float
    k3: float
    p_z: float
    p_x: float
    k_h: float
    c_h: float
    tau_h: float
    # derived once, as params.rs `Derived::new` does
    weight: float
    m_phi: float
    m_gamma: float
    h_w_ref: float


def _roller_fields(prefix: str, r: dict) -> dict:
    """One roller's fields of :class:`Params`, named ``<prefix>_x`` … ``<prefix>_lin``."""
    fields = {f"{prefix}_{k}": float(r[k]) for k in ("x", "z", "r", "k", "c", "p", "f")}
    fields[f"{prefix}_lin"] = float(r["p"]) == 1.0
    return fields


def params_of(implement) -> Params:
    """The numba parameters of a ``tillvib.Implement`` (from ``to_dict()``)."""
    d = implement.to_dict()
    ro, r1 = d["rollers"]
    e_x, e_z = (float(v) for v in d["e"])
    w_x, w_z = (float(v) for v in d["w"])
    m, l_ab, h_a, phi0 = float(d["m"]), float(d["l_ab"]), float(d["h_a"]), float(d["phi0"])
    z_w0 = h_a - l_ab * math.sin(phi0) + w_z
    return Params(
        pin=d["hitch"] == "pin",
        h_a=h_a,
        l_ab=l_ab,
        phi0=phi0,
        m=m,
        e_x=e_x,
        e_z=e_z,
        w_x=w_x,
        w_z=w_z,
        **_roller_fields("o", ro),
        **_roller_fields("o1", r1),
        c3=float(d["c3"]),
        k3=float(d["k3"]),
        p_z=float(d["p_z"]),
        p_x=float(d["p_x"]),
        k_h=float(d["k_h"]),
        c_h=float(d["c_h"]),
        tau_h=float(d["tau_h"]),
        weight=m * G,
        m_phi=m * l_ab * l_ab,
        m_gamma=m * (e_x * e_x + e_z * e_z) + float(d["i_e"]),
        h_w_ref=-z_w0,
    )


# ---- the right-hand side ------------------------------------------------------------


@numba.njit(inline="always")
def _rotated(pin, sg, cg, px, pz):
    """R(γ) p (p itself for a parallelogram hitch)."""
    if pin:
        return cg * px - sg * pz, sg * px + cg * pz
    return px, pz


@numba.njit(inline="always")
def _roller(pin, sg, cg, bz, dbx, dbz, qd0, qd1, x, z, r, k, c, p, f, lin, height, rate):
    """Force of one roller and its generalized force (kinematics.rs `Point`)."""
    rx, rz = _rotated(pin, sg, cg, x, z)
    az = bz + rz
    delta = height - az + r
    # Ż = ∂Z/∂q · q̇ with jz = (dbz, rx)
    z_rate = dbz * qd0 + rx * qd1 if pin else dbz * qd0
    delta_rate = rate - z_rate
    if lin:
        spring = k * delta
    else:
        spring = k * max(delta, 0.0) ** p
    raw = spring + c * delta_rate
    force = max(raw, 0.0) if delta > 0.0 else 0.0
    fx = -(f * force)
    # J_Pᵀ F with jx = (dbx, −rz), jz = (dbz, rx)
    return force, dbx * fx + dbz * force, -rz * fx + rx * force, delta


@numba.njit
def evaluate(par, q0, q1, qd0, qd1, h_o, h_o1, h_w, r_o, r_o1, r_w):
    """``Implement::evaluate``: (q̈_φ, q̈_γ, F_O, F_O1, h_W, δ_O, δ_O1) at state (q, q̇)
    over soil heights h and rates r under O, O₁, W (δ the rollers' penetrations). For a
    parallelogram hitch q1, qd1 are ignored and q̈_γ = 0."""
    pin = par.pin
    lab = par.l_ab
    sa = math.sin(par.phi0 + q0)
    ca = math.cos(par.phi0 + q0)
    if pin:
        sg = math.sin(q1)
        cg = math.cos(q1)
    else:
        sg = 0.0
        cg = 1.0
    bx = -(lab * ca)
    bz = par.h_a - lab * sa
    dbx = lab * sa
    dbz = -(lab * ca)

    # gravity at E and the hitch torque on φ
    e_rx, e_rz = _rotated(pin, sg, cg, par.e_x, par.e_z)
    fz = -par.weight
    gf0 = dbx * 0.0 + dbz * fz
    gf1 = -e_rz * 0.0 + e_rx * fz
    gf0 += par.tau_h - par.k_h * q0 - par.c_h * qd0

    f_o, g0, g1, d_o = _roller(
        pin, sg, cg, bz, dbx, dbz, qd0, qd1, par.o_x, par.o_z, par.o_r, par.o_k, par.o_c,
        par.o_p, par.o_f, par.o_lin, h_o, r_o,
    )  # fmt: skip
    gf0 += g0
    gf1 += g1
    f_o1, g0, g1, d_o1 = _roller(
        pin, sg, cg, bz, dbx, dbz, qd0, qd1, par.o1_x, par.o1_z, par.o1_r, par.o1_k, par.o1_c,
        par.o1_p, par.o1_f, par.o1_lin, h_o1, r_o1,
    )  # fmt: skip
    gf0 += g0
    gf1 += g1

    # working body: vertical soil force and draft at W
    w_rx, w_rz = _rotated(pin, sg, cg, par.w_x, par.w_z)
    depth = h_w - (bz + w_rz)
    depth_rate = r_w - (dbz * qd0 + w_rx * qd1 if pin else dbz * qd0)
    f_w = par.p_z + par.c3 * (depth - par.h_w_ref) + par.k3 * depth_rate
    fx = -par.p_x
    gf0 += dbx * fx + dbz * f_w
    gf1 += -w_rz * fx + w_rx * f_w

    if pin:
        # h = m J_Eᵀ (J̇_E q̇), J̇_E q̇ = ∂²r_B/∂φ² φ̇² − R(γ) e γ̇²; J_E = [[dbx, −e_rz], [dbz, e_rx]]
        m = par.m
        pd2 = qd0 * qd0
        gd2 = qd1 * qd1
        acx = -bx * pd2 - e_rx * gd2
        acz = dbx * pd2 - e_rz * gd2
        h0 = m * (dbx * acx + dbz * acz)
        h1 = m * (-e_rz * acx + e_rx * acz)
        m12 = m * (dbx * -e_rz + dbz * e_rx)
        m11 = par.m_phi
        m22 = par.m_gamma
        r0 = gf0 - h0
        r1 = gf1 - h1
        inv_det = 1.0 / (m11 * m22 - m12 * m12)
        qdd0 = (m22 * r0 - m12 * r1) * inv_det
        return qdd0, (m11 * r1 - m12 * r0) * inv_det, f_o, f_o1, depth, d_o, d_o1
    return gf0 / par.m_phi, 0.0, f_o, f_o1, depth, d_o, d_o1


# ---- the self-check -----------------------------------------------------------------


def random_states(implement, n, rng):
    """``n`` states near the flat equilibrium: q* ± 0.05 rad, q̇ ± 1 rad/s, soil heights
    ± 3 cm and rates ± 0.5 m/s (enough for rollers to lift off or press in hard)."""
    q_star = np.zeros(2)
    q_star[: implement.dof] = implement.equilibrium().q
    q = q_star + rng.uniform(-0.05, 0.05, (n, 2))
    qd = rng.uniform(-1.0, 1.0, (n, 2))
    if implement.dof == 1:
        q[:, 1] = 0.0
        qd[:, 1] = 0.0
    h = rng.uniform(-0.03, 0.03, (n, 3))
    hr = rng.uniform(-0.5, 0.5, (n, 3))
    return q, qd, h, hr


def check_against_tillvib(implement, n=200, seed=0, rel=1e-10):
    """Compares :func:`evaluate` with ``Implement.accelerations`` at ``n`` random states.

    Each output must agree to ``rel`` relative to max(|tillvib|, floor), with floors
    g/l_ab for the accelerations (near equilibrium q̈ is a small difference of terms of
    that size), the weight m g for the roller forces, and 1 m for the depth. Returns
    a dict with the worst scaled errors (in units of ``rel``'s argument: error/scale),
    how many states had each roller in contact, and ``ok``.
    """
    par = params_of(implement)
    dof = implement.dof
    rng = np.random.default_rng(seed)
    q, qd, h, hr = random_states(implement, n, rng)
    scales = {"qdd": G / par.l_ab, "roller_force": par.weight, "depth": 1.0}
    worst = {"qdd": 0.0, "roller_force": 0.0, "depth": 0.0}
    in_contact = [0, 0]
    for i in range(n):
        ref = implement.accelerations(list(q[i, :dof]), list(qd[i, :dof]), list(h[i]), list(hr[i]))
        got = evaluate(par, q[i, 0], q[i, 1], qd[i, 0], qd[i, 1], *h[i], *hr[i])
        pairs = {
            "qdd": (np.asarray(got[:dof]), np.asarray(ref.qdd)),
            "roller_force": (np.asarray(got[2:4]), np.asarray(ref.roller_force)),
            "depth": (np.asarray([got[4]]), np.asarray([ref.depth])),
        }
        for key, (a, b) in pairs.items():
            err = np.abs(a - b) / np.maximum(np.abs(b), scales[key])
            worst[key] = max(worst[key], float(np.max(err)))
        for r in range(2):
            in_contact[r] += int(ref.roller_force[r] > 0.0)
    ok = all(v <= rel for v in worst.values()) and all(np.isfinite(list(worst.values())))
    return {"worst": worst, "in_contact": in_contact, "states": n, "ok": ok}


# ---- the integrator -----------------------------------------------------------------


@numba.njit(inline="always")
def _cubic_point(prof, pos):
    """The height a fraction past sample i = ⌊pos⌋: the cubic through samples i − 1 … i + 2
    (Lagrange weights; before the first sample the quadratic through the next three
    extrapolated, beyond the last the last repeated), as track.rs reads a point."""
    top = prof.shape[0] - 1
    i = int(pos)
    f = pos - i
    b = prof[min(i, top)]
    c = prof[min(i + 1, top)]
    d = prof[min(i + 2, top)]
    a = 3.0 * (b - c) + d if i == 0 else prof[min(i - 1, top)]
    fm, f1, f2 = f + 1.0, f - 1.0, f - 2.0
    w0 = -f * f1 * f2 / 6.0
    w1 = fm * f1 * f2 / 2.0
    w2 = -fm * f * f2 / 2.0
    w3 = fm * f * f1 / 6.0
    return (w0 * a + w1 * b) + (w2 * c + w3 * d)


@numba.njit(inline="always")
def _heights_at_step(prof, n, per_step, off_o, off_o1, off_w):
    """Heights under O, O₁, W at t_n (the four-sample cubic at each point, track.rs)."""
    base = (n + 0.0) * per_step
    return (
        _cubic_point(prof, base + off_o),
        _cubic_point(prof, base + off_o1),
        _cubic_point(prof, base + off_w),
    )


@numba.njit(inline="always")
def _rates(um, u0, u1, u2, inv_6dt):
    """The rates at t_n, t_n + dt/2, t_{n+1} of the cubic through the heights at
    t_{n−1} … t_{n+2} (track.rs cubic_rates)."""
    start = ((6.0 * u1 - 3.0 * u0) - (2.0 * um + u2)) * inv_6dt
    mid = (27.0 * (u1 - u0) + (um - u2)) * (0.25 * inv_6dt)
    end = ((3.0 * u1 - 6.0 * u0) + (um + 2.0 * u2)) * inv_6dt
    return start, mid, end


#: The engine's landing sub-steps (engine/step.rs LANDING_SUBSTEP_SCALE, ..._MAX): a step
#: in which a roller lands is taken again as ⌈τ/dt⌉ sub-steps, 2 to 256 (docs/model.md §4.2).
LANDING_SUBSTEP_SCALE = 0.016
LANDING_SUBSTEPS_MAX = 256


@numba.njit(inline="always")
def _at(um, u0, u1, u2, s, inv_dt):
    """The height and rate at the fraction s of the step of the cubic through the heights
    at t_{n−1} … t_{n+2} (track.rs cubic_weights, Cubic::at)."""
    sm, s1, s2 = s + 1.0, s - 1.0, s - 2.0
    q = 3.0 * s * s
    h = (-s * s1 * s2 / 6.0 * um + sm * s1 * s2 / 2.0 * u0) + (
        -sm * s * s2 / 2.0 * u1 + sm * s * s1 / 6.0 * u2
    )
    d = (-(q - 6.0 * s + 2.0) / 6.0 * um + (q - 4.0 * s - 1.0) / 2.0 * u0) + (
        -(q - 2.0 * s - 2.0) / 2.0 * u1 + (q - 1.0) / 6.0 * u2
    )
    return h, d * inv_dt


@numba.njit(inline="always")
def _mid(um, u0, u1, u2):
    """The cubic's height at mid-step (track.rs cubic_mid)."""
    return 0.0625 * (9.0 * (u0 + u1) - (um + u2))


@numba.njit(parallel=True, cache=True)
def rk4_nonlinear(par, profiles, offsets, per_step, dt, steps, warmup_steps, depth_star, tol, q0):
    """Fixed-step RK4 of the nonlinear model over ``profiles`` (one row per run, all three
    points reading the same track), run r from rest at ``q0[r]``. The input is the
    nonlinear integrators' of engine/track.rs: each point's height at the step times the
    cubic through the four samples around it (``offsets`` in samples from the start of the
    track), each stage reading the height and rate of the cubic through the heights at
    t_{n−1} … t_{n+2}; a step in which a roller lands is taken again in sub-steps, as
    rk4.rs does. Statistics (``STAT_COLUMNS``) count samples n ≥ ``warmup_steps``,
    n = 0..steps, as engine/stats.rs does; the first and last counted Δh² give its
    trapezoid mean square."""
    runs = profiles.shape[0]
    out = np.empty((runs, _NSTAT))
    off_o = offsets[0]
    off_o1 = offsets[1]
    off_w = offsets[2]
    inv_6dt = 1.0 / (6.0 * dt)
    inv_dt = 1.0 / dt
    half = 0.5 * dt
    sixth = dt / 6.0
    sub = min(max(math.ceil(LANDING_SUBSTEP_SCALE / dt), 2), LANDING_SUBSTEPS_MAX)
    for r in numba.prange(runs):
        prof = profiles[r]
        x0 = q0[r, 0]
        x1 = q0[r, 1]
        x2 = 0.0
        x3 = 0.0
        cnt = 0
        s_sum = 0.0
        s_sq = 0.0
        s_max = 0.0
        exceed = 0
        lifted0 = 0
        lifted1 = 0
        liftoffs0 = 0
        liftoffs1 = 0
        min_f0 = np.inf
        min_f1 = np.inf
        fsq0 = 0.0
        fsq1 = 0.0
        first_sq = 0.0
        last_sq = 0.0
        prev0 = False
        prev1 = False
        diverged = -1
        u0o, u0o1, u0w = _heights_at_step(prof, 0, per_step, off_o, off_o1, off_w)
        u1o, u1o1, u1w = _heights_at_step(prof, 1, per_step, off_o, off_o1, off_w)
        u2o, u2o1, u2w = _heights_at_step(prof, 2, per_step, off_o, off_o1, off_w)
        umo = 3.0 * (u0o - u1o) + u2o
        umo1 = 3.0 * (u0o1 - u1o1) + u2o1
        umw = 3.0 * (u0w - u1w) + u2w
        for n in range(steps + 1):
            if n < steps:
                u2o, u2o1, u2w = _heights_at_step(prof, n + 2, per_step, off_o, off_o1, off_w)
                so, mro, eo = _rates(umo, u0o, u1o, u2o, inv_6dt)
                so1, mro1, eo1 = _rates(umo1, u0o1, u1o1, u2o1, inv_6dt)
                sw, mrw, ew = _rates(umw, u0w, u1w, u2w, inv_6dt)
            else:
                # the last sample: the end rate of the last step's cubic
                bo, bo1, bw = _heights_at_step(prof, steps - 2, per_step, off_o, off_o1, off_w)
                so = _rates(bo, umo, u0o, u1o, inv_6dt)[2]
                so1 = _rates(bo1, umo1, u0o1, u1o1, inv_6dt)[2]
                sw = _rates(bw, umw, u0w, u1w, inv_6dt)[2]
            # k1, which is also the output sample at t_n
            a0, a1, f0, f1, depth, p0, p1 = evaluate(
                par, x0, x1, x2, x3, u0o, u0o1, u0w, so, so1, sw
            )
            if n >= warmup_steps:
                dh = depth - depth_star
                s_sum += dh
                s_sq += dh * dh
                if cnt == 0:
                    first_sq = dh * dh
                last_sq = dh * dh
                ab = abs(dh)
                s_max = max(s_max, ab)
                exceed += ab > tol
                c0 = f0 > 0.0
                c1 = f1 > 0.0
                lifted0 += not c0
                lifted1 += not c1
                min_f0 = min(min_f0, f0)
                min_f1 = min(min_f1, f1)
                fsq0 += f0 * f0
                fsq1 += f1 * f1
                if cnt > 0:
                    liftoffs0 += prev0 and not c0
                    liftoffs1 += prev1 and not c1
                prev0 = c0
                prev1 = c1
                cnt += 1
            if n == steps:
                break
            mo = _mid(umo, u0o, u1o, u2o)
            mo1 = _mid(umo1, u0o1, u1o1, u2o1)
            mw = _mid(umw, u0w, u1w, u2w)
            k10, k11, k12, k13 = x2, x3, a0, a1
            y0 = x0 + half * k10
            y1 = x1 + half * k11
            y2 = x2 + half * k12
            y3 = x3 + half * k13
            a0, a1, _, _, _, d0, d1 = evaluate(par, y0, y1, y2, y3, mo, mo1, mw, mro, mro1, mrw)
            reach0 = max(p0, d0)
            reach1 = max(p1, d1)
            k20, k21, k22, k23 = y2, y3, a0, a1
            y0 = x0 + half * k20
            y1 = x1 + half * k21
            y2 = x2 + half * k22
            y3 = x3 + half * k23
            a0, a1, _, _, _, d0, d1 = evaluate(par, y0, y1, y2, y3, mo, mo1, mw, mro, mro1, mrw)
            reach0 = max(reach0, d0)
            reach1 = max(reach1, d1)
            k30, k31, k32, k33 = y2, y3, a0, a1
            y0 = x0 + dt * k30
            y1 = x1 + dt * k31
            y2 = x2 + dt * k32
            y3 = x3 + dt * k33
            a0, a1, _, _, _, d0, d1 = evaluate(par, y0, y1, y2, y3, u1o, u1o1, u1w, eo, eo1, ew)
            reach0 = max(reach0, d0)
            reach1 = max(reach1, d1)
            if (p0 > 0.0 or reach0 <= 0.0) and (p1 > 0.0 or reach1 <= 0.0):
                x0 = x0 + sixth * (k10 + 2.0 * (k20 + k30) + y2)
                x1 = x1 + sixth * (k11 + 2.0 * (k21 + k31) + y3)
                x2 = x2 + sixth * (k12 + 2.0 * (k22 + k32) + a0)
                x3 = x3 + sixth * (k13 + 2.0 * (k23 + k33) + a1)
            else:
                # a roller lands within the step: the step again in sub-steps, each stage
                # reading the step's cubic at its own time (rk4.rs with_landings)
                h = dt / sub
                h_half = 0.5 * h
                h_sixth = h / 6.0
                for j in range(sub):
                    fr = j + 0.0
                    sa, sb, sc = fr / sub, (fr + 0.5) / sub, (fr + 1.0) / sub
                    hao, rao = _at(umo, u0o, u1o, u2o, sa, inv_dt)
                    hao1, rao1 = _at(umo1, u0o1, u1o1, u2o1, sa, inv_dt)
                    haw, raw = _at(umw, u0w, u1w, u2w, sa, inv_dt)
                    hbo, rbo = _at(umo, u0o, u1o, u2o, sb, inv_dt)
                    hbo1, rbo1 = _at(umo1, u0o1, u1o1, u2o1, sb, inv_dt)
                    hbw, rbw = _at(umw, u0w, u1w, u2w, sb, inv_dt)
                    hco, rco = _at(umo, u0o, u1o, u2o, sc, inv_dt)
                    hco1, rco1 = _at(umo1, u0o1, u1o1, u2o1, sc, inv_dt)
                    hcw, rcw = _at(umw, u0w, u1w, u2w, sc, inv_dt)
                    a0, a1, _, _, _, _, _ = evaluate(
                        par, x0, x1, x2, x3, hao, hao1, haw, rao, rao1, raw
                    )
                    k10, k11, k12, k13 = x2, x3, a0, a1
                    y0 = x0 + h_half * k10
                    y1 = x1 + h_half * k11
                    y2 = x2 + h_half * k12
                    y3 = x3 + h_half * k13
                    a0, a1, _, _, _, _, _ = evaluate(
                        par, y0, y1, y2, y3, hbo, hbo1, hbw, rbo, rbo1, rbw
                    )
                    k20, k21, k22, k23 = y2, y3, a0, a1
                    y0 = x0 + h_half * k20
                    y1 = x1 + h_half * k21
                    y2 = x2 + h_half * k22
                    y3 = x3 + h_half * k23
                    a0, a1, _, _, _, _, _ = evaluate(
                        par, y0, y1, y2, y3, hbo, hbo1, hbw, rbo, rbo1, rbw
                    )
                    k30, k31, k32, k33 = y2, y3, a0, a1
                    y0 = x0 + h * k30
                    y1 = x1 + h * k31
                    y2 = x2 + h * k32
                    y3 = x3 + h * k33
                    a0, a1, _, _, _, _, _ = evaluate(
                        par, y0, y1, y2, y3, hco, hco1, hcw, rco, rco1, rcw
                    )
                    x0 = x0 + h_sixth * (k10 + 2.0 * (k20 + k30) + y2)
                    x1 = x1 + h_sixth * (k11 + 2.0 * (k21 + k31) + y3)
                    x2 = x2 + h_sixth * (k12 + 2.0 * (k22 + k32) + a0)
                    x3 = x3 + h_sixth * (k13 + 2.0 * (k23 + k33) + a1)
            if not math.isfinite(x0 + x1 + x2 + x3):
                diverged = n + 1
                break
            umo, u0o, u1o = u0o, u1o, u2o
            umo1, u0o1, u1o1 = u0o1, u1o1, u2o1
            umw, u0w, u1w = u0w, u1w, u2w
        row = out[r]
        row[0] = cnt
        row[1] = s_sum
        row[2] = s_sq
        row[3] = s_max
        row[4] = exceed
        row[5] = lifted0
        row[6] = lifted1
        row[7] = liftoffs0
        row[8] = liftoffs1
        row[9] = min_f0
        row[10] = min_f1
        row[11] = fsq0
        row[12] = fsq1
        row[13] = diverged
        row[14] = first_sq
        row[15] = last_sq
    return out


class Setup(NamedTuple):
    """What a run needs besides its profile: the step grid tillvib resolves."""

    params: Params
    steps: int
    warmup_steps: int
    samples: int
    dt: float
    dx: float
    offsets: np.ndarray  # O, O₁, W from the rearmost point, in samples
    per_step: float
    depth_star: float


def setup(implement, field, speed, duration, dt, warmup):
    """The grid of ``tillvib.batch(implement, field, speed, duration, dt=dt,
    warmup=warmup)``: N = round(T/dt) steps, n_w = ceil(warmup/dt) warm-up steps,
    dx = V₀ dt, and the number of profile samples per run, read from
    ``tillvib._core.Simulation`` so that the profiles are the very same (by hand: the
    travel of N + 1 steps plus the track span, plus two samples, or the band's longest
    wave if that is longer)."""
    from tillvib import _core

    sim = _core.Simulation(implement, field, speed, duration, dt=dt, warmup=warmup)
    samples, dx = sim.profile_sampling
    off = np.asarray(implement.track_offsets(), dtype=np.float64)
    off = off - off.min()
    return Setup(
        params=params_of(implement),
        steps=int(sim.steps),
        warmup_steps=int(sim.steps) + 1 - int(sim.counted_samples),
        samples=int(samples),
        dt=float(sim.dt),
        dx=float(dx),
        offsets=off / dx,
        per_step=speed * dt / dx,
        depth_star=float(implement.equilibrium().working_depth),
    )


def start_states(implement, profiles, s):
    """Rest in the static equilibrium on each run's heights at t = 0 (as tillvib starts:
    linear between the two samples around each point, engine/rk4.rs start)."""
    q0 = np.zeros((profiles.shape[0], 2))
    for r in range(profiles.shape[0]):
        prof = profiles[r]
        u0 = []
        for off in s.offsets:
            i = int(off)
            f = off - i
            u0.append(prof[i] + f * (prof[i + 1] - prof[i]))
        q0[r, : implement.dof] = implement.equilibrium(u0).q
    return q0


_FASTMATH_KERNEL = []


def rk4_fastmath():
    """:func:`rk4_nonlinear` and :func:`evaluate` compiled again with ``fastmath=True``
    (reassociation, FMA contraction: what a user chasing speed would add). Same source;
    results differ from the exact arithmetic by round-off. Not cached (numba's cache
    does not key on the flags); compiled on the first call."""
    if not _FASTMATH_KERNEL:
        ev = numba.njit(fastmath=True)(evaluate.py_func)
        fn = rk4_nonlinear.py_func
        glb = {**fn.__globals__, "evaluate": ev}
        body = types.FunctionType(fn.__code__, glb, fn.__name__, fn.__defaults__, fn.__closure__)
        _FASTMATH_KERNEL.append(numba.njit(parallel=True, fastmath=True)(body))
    return _FASTMATH_KERNEL[0]


def integrate(s, profiles, q0, tolerance=0.02, kernel=None):
    """:func:`rk4_nonlinear` (or ``kernel``, e.g. :func:`rk4_fastmath`) with the grid of
    ``s``: per-run statistics, one row per run. The runs are handed to the threads four
    at a time as they come free (as tillvib's work-stealing groups of four lanes are),
    not split in equal halves up front, so a thread slowed by other load does not hold
    up the rest."""
    with numba.parallel_chunksize(4):
        return _integrate(s, profiles, q0, tolerance, kernel)


def _integrate(s, profiles, q0, tolerance, kernel):
    return (kernel or rk4_nonlinear)(
        s.params,
        profiles,
        s.offsets,
        s.per_step,
        s.dt,
        s.steps,
        s.warmup_steps,
        s.depth_star,
        tolerance,
        q0,
    )


def rms_depth_deviation(stats):
    """Per-run RMS Δh from :func:`rk4_nonlinear`'s statistics: the trapezoid rule over the
    counted samples, as engine/stats.rs takes a nonlinear run's time means."""
    return np.sqrt((stats[:, 2] - 0.5 * (stats[:, 14] + stats[:, 15])) / (stats[:, 0] - 1))
