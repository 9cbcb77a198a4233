"""Test helpers for gmrt_lqg: config paths, a literal transcription of the Appendix A programs,
the issue's tolerance rule. (A uniquely named module: every package's tests have a conftest.)"""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np

ROOT = Path(os.environ.get('GMRT_ROOT', Path(__file__).resolve().parents[3]))


def config(name: str) -> Path:
    return ROOT / 'config' / name


def program_matrices(juc: float):
    """Lines 8-62 of the Appendix A programs, transcribed literally (MATLAB -> numpy)."""
    jm = .066768; jg = 3.5; jc = 2 * 0.995e6; bm = .005424; bg = 4379.2; bc = 7.8336e6; buc = 1.34368e7
    kmg = 1e7; kgp = 5.0864e9; kad = 1.428e9; n = 1505; ns = 12.6; kf = .0625
    R1 = 24e3; R2 = 24e3; R3 = 24e3; R4 = 20e3; R28 = 180e3; R66 = 100e3; R25 = 27.4e3; R26 = 13.7e3
    C4 = 0.22e-6; C5 = 0.68e-6; kt = 0.56
    K = 2 * .1614 / R25
    N = 1 / R26
    Zw0 = R4 * (R1 + R2) / (R1 * R2 + (R1 + R2) * (R3 + R4))
    Zw1 = R4 / ((R1 * R2 + (R1 + R2) * (R3 + R4)) * C4)
    Pw1 = (R1 + R3 + R4) / ((R1 * R2 + (R1 + R2) * (R3 + R4)) * C4)
    Pz1 = 1 / ((R28 + R66) * C5)
    Zz1 = R66 / ((R66 + R28) * C5)
    Zz0 = R28 * R66 / (R28 + R66)
    A = np.array([
        [0, 1, 0, 0, 0, 0, 0, 0, 0, 0],
        [-kmg / (jm * n**2), (-bm / jm - Zz0 * Zw0 * K * kt / (kf * jm)), kmg / (jm * n), 0, 0, 0, 0, 0,
         kt * 1 / (jm * kf), -kt * 1 * Zz0 / (jm * kf)],
        [0, 0, 0, 1, 0, 0, 0, 0, 0, 0],
        [kmg / (jg * n), 0, -(kmg + kgp / ns**2) / jg, -bg / jg, kgp / (jg * ns), 0, 0, 0, 0, 0],
        [0, 0, 0, 0, 0, 1, 0, 0, 0, 0],
        [0, 0, kgp / (jc * ns), 0, -(kgp + kad) / jc, -(bc + buc) / jc, kad / jc, buc / jc, 0, 0],
        [0, 0, 0, 0, 0, 0, 0, 1, 0, 0],
        [0, 0, 0, 0, kad / juc, buc / juc, -kad / juc, -buc / juc, 0, 0],
        [0, -Zw0 * K * (Zz1 - Zz0 * Pz1), 0, 0, 0, 0, 0, 0, -Pz1, -(Zz1 - Zz0 * Pz1)],
        [0, K * (Zw1 - Zw0 * Pw1), 0, 0, 0, 0, 0, 0, 0, -Pw1]], dtype=float)
    B = np.array([[0], [kt * Zz0 * N / (jm * kf)], [0], [0], [0], [0], [0], [0], [N * (Zz1 - Zz0 * Pz1)], [0]])
    C2 = np.concatenate([-Zz0 * Zw0 * np.array([0, 1, 0, 0, 0, 0, 0, 0.0]) * K, [1, -Zz0 * 1]])
    return A, B, C2, {'Zz0': Zz0, 'N': N, 'kf': kf}


def within_seed(ours, seed, rel=0.01, small=1e-3):
    """The issue's rule: each entry within `rel` of the seed; entries under `small` of their row's
    largest within `small` x that largest, absolute. Returns the list of offending (index, ours, seed)."""
    ours, seed = np.atleast_2d(ours), np.atleast_2d(seed)
    bad = []
    for i in range(seed.shape[0]):
        big = np.max(np.abs(seed[i]))
        for j in range(seed.shape[1]):
            s, o = seed[i, j], ours[i, j]
            if abs(s) < small * big:
                ok = abs(o - s) <= small * big
            else:
                ok = abs(o - s) <= rel * abs(s)
            if not ok:
                bad.append(((i, j), o, s))
    return bad
