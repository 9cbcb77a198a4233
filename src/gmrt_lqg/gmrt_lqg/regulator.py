"""The checked LQ regulator problem: validate (A, B, Q, R), then solve the Riccati equation.

Used by the LQR, the tracker, the LQI design and (in its dual form) the estimator.
Every refusal names the matrix, its config key and the state concerned.
"""
from __future__ import annotations

from typing import Sequence

import numpy as np

from gmrt_lqg.checks import (DesignError, as_matrix, check_detectable, check_pd, check_psd, check_shape,
                             check_stabilisable)
from gmrt_lqg.riccati import RiccatiSolution, care, dare

__all__ = ['lq_regulator']


def lq_regulator(A, B, Q, R, *, q_name: str, r_name: str, labels: Sequence[str] | None = None,
                 label: str = 'LQ regulator', S=None, dt: float | None = None) -> RiccatiSolution:
    """u = -K x minimising the integral (sum when `dt`) of x'Qx + 2x'Su + u'Ru, checked.

    `q_name`/`r_name` are how the weights are named in errors, e.g. 'Q (lqg.lqr_Q)'.
    """
    A = as_matrix('A (design model)', A)
    n = A.shape[0]
    check_shape('A (design model)', A, (n, n))
    B = as_matrix('B (design model)', B)
    if B.shape[0] != n:
        raise DesignError(f'B (design model) has {B.shape[0]} rows but A has {n} states (dimension mismatch)')
    m = B.shape[1]
    Q = check_psd(q_name, as_matrix(q_name, Q, (n, n)), labels)
    R = check_pd(r_name, as_matrix(r_name, R, (m, m)))
    if S is not None:
        S = as_matrix('S (cross weight)', S, (n, m))
        W = np.block([[Q, S], [S.T, R]])
        check_psd(f'[{q_name}, S; S\', {r_name}] (sampled cost)', W, list(labels or []) + ['u'])
    continuous = dt is None
    check_stabilisable(f'{label}: (A, B)', A, B, labels, continuous=continuous, dt=dt)
    Qt = Q if S is None else Q - S @ np.linalg.solve(R, S.T)
    check_detectable(f'{label}: (A, {q_name})', A, Qt, labels, continuous=continuous, dt=dt, weight=True)
    solve = care if continuous else dare
    return solve(A, B, Q, R, S=S, label=label)
