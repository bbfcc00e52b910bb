"""A rig's log made independently of flexjoint: the plant (4)-(5) with viscous and
Coulomb friction and a torque offset, under a motor-angle PD that follows a
multisine, read by quantising encoders at a fixed rate, the torque held over each
sample. Classical RK4 in plain Python (imports nothing of flexjoint)."""

from __future__ import annotations

import math

import numpy as np

TRUE = {"J": 2.2, "b_link": 0.3, "mgL": 21.56, "K": 11.0, "I": 0.55, "b_motor": 0.2,
        "coulomb_motor": 0.5, "tau_offset": 0.1}
WIDTH = 0.05


def rate(x: np.ndarray, tau: float, p: dict[str, float]) -> np.ndarray:
    q, th, q1, th1 = x
    spring = p["K"] * (q - th)
    q2 = (-spring - p["mgL"] * math.sin(q) - p["b_link"] * q1) / p["J"]
    friction = p["b_motor"] * th1 + p["coulomb_motor"] * math.tanh(th1 / WIDTH)
    th2 = (spring + tau + p["tau_offset"] - friction) / p["I"]
    return np.array([q1, th1, q2, th2])


def multisine(t: np.ndarray, frequencies: tuple[float, ...], amplitude: float,
              seed: int) -> np.ndarray:
    """Equal-amplitude sines (Hz) with Schroeder-like random phases, peak ~amplitude."""
    phases = np.random.default_rng(seed).uniform(0, 2 * np.pi, len(frequencies))
    signal = sum(np.sin(2 * np.pi * f * t + ph) for f, ph in zip(frequencies, phases, strict=True))
    return amplitude * signal / np.max(np.abs(signal))


def make_log(duration: float = 20.0, rate_hz: float = 1000.0, counts: int = 4096,
             frequencies: tuple[float, ...] = (0.1, 0.23, 0.41, 0.67, 0.9, 1.3, 1.9, 2.7),
             amplitude: float = 0.8, kp: float = 40.0, kd: float = 6.0, limit: float = 50.0,
             seed: int = 0, p: dict[str, float] | None = None) -> dict[str, np.ndarray]:
    p = dict(TRUE if p is None else p)
    dt = 1.0 / rate_hz
    n = round(duration * rate_hz) + 1
    t = np.arange(n) * dt
    r = multisine(t, frequencies, amplitude, seed)
    quantum = 2 * np.pi / counts
    x = np.zeros(4)
    Q, TH, TAU = np.zeros(n), np.zeros(n), np.zeros(n)
    last = 0.0
    sub = 4
    h = dt / sub
    for k in range(n):
        qm = round(x[0] / quantum) * quantum
        thm = round(x[1] / quantum) * quantum
        velocity = (thm - last) / dt if k else 0.0
        last = thm
        tau = min(max(kp * (r[k] - thm) - kd * velocity + p["mgL"] * math.sin(r[k]), -limit),
                  limit)
        Q[k], TH[k], TAU[k] = qm, thm, tau
        for _ in range(sub):
            k1 = rate(x, tau, p)
            k2 = rate(x + 0.5 * h * k1, tau, p)
            k3 = rate(x + 0.5 * h * k2, tau, p)
            k4 = rate(x + h * k3, tau, p)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return {"t": t, "q": Q, "theta": TH, "tau": TAU}


def write_log(path, log: dict[str, np.ndarray], names=("t", "q", "theta", "tau")) -> None:  # type: ignore[no-untyped-def]
    columns = np.column_stack([log[k] for k in ("t", "q", "theta", "tau")])
    np.savetxt(path, columns, delimiter=",", header=",".join(names), comments="", fmt="%.10g")


if __name__ == "__main__":  # python tests/rig_log.py rig.csv [duration]
    import sys

    write_log(sys.argv[1], make_log(duration=float(sys.argv[2]) if len(sys.argv) > 2 else 40.0))
