"""The 2-DOF arm (3.24) and the thesis's laws on it, batch-vectorised in NumPy, for baselines.

Written independently of jaxctrl for the benchmarks' SciPy and NumPy baselines: the same plant
(§3.4 values, no friction), the same laws (computed-torque PID (2.1)-(2.2), SMCB (2.14) + (2.25),
PIDSMCB (3.5) + (3.15) with the corrective term D K_d^-1 K_w tanh(s / phi)), the reference
q_d = [sin t, cos t] and a step disturbance. State y (N, 6) = [q, qd, int e]; gains (N, 2) or
(N, 1) arrays in a dict.
"""

from __future__ import annotations

import numpy as np

M1 = M2 = 10.0
L1 = L2 = 0.5
G = 9.8


def arm_terms(q, qd):
    """D (entries d11, d12, d22) and h = C qd + G of (3.24), batched."""
    c2, s2 = np.cos(q[:, 1]), np.sin(q[:, 1])
    d11 = (M1 / 3 + M2) * L1**2 + M2 * L2**2 / 3 + M2 * L1 * L2 * c2
    d12 = M2 * (L2**2 / 3 + 0.5 * L1 * L2 * c2)
    d22 = np.full_like(c2, M2 * L2**2 / 3)
    hh = M2 * L1 * L2 * s2
    cor = np.stack([(-hh * qd[:, 0] - 0.5 * hh * qd[:, 1]) * qd[:, 1], 0.5 * hh * qd[:, 0] ** 2], axis=1)
    c1, c12 = np.cos(q[:, 0]), np.cos(q[:, 0] + q[:, 1])
    grav = np.stack([((0.5 * M1 + M2) * L1 * c1 + 0.5 * M2 * L2 * c12) * G, 0.5 * M2 * L2 * c12 * G], axis=1)
    return d11, d12, d22, cor + grav


def reference(t):
    """q_d, qd_d, qdd_d of [sin t, cos t]."""
    qr = np.array([np.sin(t), np.cos(t)])
    return qr, np.array([np.cos(t), -np.sin(t)]), -qr


def control(law, e, ed, z, qdd_r, gains):
    """The acceleration command v (tau = D v + h) of `law`: "pid", "smcb" or "pidsmcb"."""
    if law == "pid":
        return qdd_r + gains["Kp"] * e + gains["Ki"] * z + gains["Kd"] * ed
    if law == "smcb":
        s = ed + gains["lam"] * e
        return qdd_r + gains["lam"] * ed + gains["K_w"] * np.tanh(s / gains["phi"])
    if law == "pidsmcb":
        kp, ki, kd = gains["Kp"], gains["Ki"], gains["Kd"]
        s = kp * e + ki * z + kd * ed
        return qdd_r + (kp * ed + ki * e) / kd + gains["K_w"] / kd * np.tanh(s / gains["phi"])
    raise ValueError(law)


def closed_loop(t, y, law, gains, step, t_step):
    q, qd, z = y[:, 0:2], y[:, 2:4], y[:, 4:6]
    d11, d12, d22, h = arm_terms(q, qd)
    qr, qdr, qddr = reference(t)
    e, ed = qr - q, qdr - qd
    v = control(law, e, ed, z, qddr, gains)
    tau = np.stack([d11 * v[:, 0] + d12 * v[:, 1], d12 * v[:, 0] + d22 * v[:, 1]], axis=1) + h
    rhs = tau + (step if t >= t_step else 0.0) - h
    det = d11 * d22 - d12 * d12
    qdd = np.stack([d22 * rhs[:, 0] - d12 * rhs[:, 1], d11 * rhs[:, 1] - d12 * rhs[:, 0]], axis=1) / det[:, None]
    return np.concatenate([qd, qdd, e], axis=1)


def _iste(ts, e):
    w = ts.reshape((-1,) + (1,) * (e.ndim - 1)) * e**2
    dt = np.diff(ts).reshape((-1,) + (1,) * (e.ndim - 1))
    total = np.sum(0.5 * dt * (w[1:] + w[:-1]), axis=0)
    return total.sum(axis=-1)


def rk4_iste(law, gains, y0, t1, dt, save_every, step, t_step):
    """ISTE per rollout of a batch, RK4 at dt (the same steps as jaxctrl), inf if diverged."""
    n_steps = int(round(t1 / dt))
    y = np.array(y0, dtype=float)
    samples = [reference(0.0)[0] - y[:, 0:2]]
    with np.errstate(all="ignore"):
        for i in range(n_steps):
            t = i * dt
            k1 = closed_loop(t, y, law, gains, step, t_step)
            k2 = closed_loop(t + dt / 2, y + dt / 2 * k1, law, gains, step, t_step)
            k3 = closed_loop(t + dt / 2, y + dt / 2 * k2, law, gains, step, t_step)
            k4 = closed_loop(t + dt, y + dt * k3, law, gains, step, t_step)
            y = y + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            if (i + 1) % save_every == 0:
                samples.append(reference((i + 1) * dt)[0] - y[:, 0:2])
        e = np.stack(samples)
        ts = np.arange(e.shape[0]) * dt * save_every
        cost = _iste(ts, e)
    return np.where(np.isfinite(cost), cost, np.inf)


def scipy_iste(law, gains, y0, t1, dt, save_every, step, t_step, rtol=1e-8, atol=1e-10):
    """ISTE of one rollout with SciPy's solve_ivp (RK45) on the same sample grid."""
    import scipy.integrate

    ts = np.arange(int(round(t1 / dt)) // save_every + 1) * dt * save_every
    one = {k: np.asarray(v)[None] for k, v in gains.items()}

    def rhs(t, y):
        return closed_loop(t, y[None], law, one, step, t_step)[0]

    with np.errstate(all="ignore"):
        sol = scipy.integrate.solve_ivp(rhs, (0, t1), np.asarray(y0, dtype=float), t_eval=ts,
                                        rtol=rtol, atol=atol, max_step=dt * 10)
    if sol.status != 0 or sol.y.shape[1] != ts.size:
        return np.inf
    e = np.stack([np.sin(ts), np.cos(ts)], 1) - sol.y[0:2].T
    cost = float(_iste(ts, e))
    return cost if np.isfinite(cost) else np.inf
