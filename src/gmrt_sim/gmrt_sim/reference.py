"""Reference integration of the same hybrid model: scipy `solve_ivp` (Radau, tight
tolerances, exact Jacobian) stepped between position-loop samples.

Used by ``gmrt bench sim`` and the tests to check the fast fixed-step kernel.
Friction is sliding Coulomb friction -T_c sign(omega) (no stick phase), so the
reference is valid for runs without velocity reversals, such as tracking.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp

from gmrt_common import kernel as K
from gmrt_sim.batch import Simulator

__all__ = ['ReferenceSimulator']


class ReferenceSimulator(Simulator):
    """Same scenario and digital loop as :class:`Simulator`; the analog part by solve_ivp."""

    #: tolerances: 1e-10 rad absolute is 2e-5 arcsec, far below the 0.1 arcsec check
    rtol = 1e-8
    atol = 1e-10

    def _mode_input(self, x, u):
        """Mode and held inputs at state x, decided as the kernel decides them (continuously here)."""
        cfg, idx, m = self.cfg.cfg, self.cfg.idx, self.model
        u = u.copy()
        mode = K.select_mode(x.copy(), u, m.C, m.D, cfg, idx)
        for c in range(int(cfg[K.N_FRIC])):
            u[idx[K.U_TAU_F + c]] = -cfg[K.F_TC + c] * np.sign(x[idx[K.I_OMEGA + c]])
        return mode, u

    def _advance(self, x, u_ext, y_buf, x_rec, rec, mode_buf) -> None:
        m, h = self.model, self.h
        if m.topology.feedback is not None:
            raise NotImplementedError('the reference integration has no delay inside the loop (effects.delay.at)')
        n = u_ext.shape[0]
        # split the interval where the held inputs change
        change = np.nonzero(np.any(np.diff(u_ext, axis=0) != 0.0, axis=1))[0] + 1
        bounds = np.concatenate([[0], change, [n]])
        rec_steps = np.arange(rec, n + 1, rec)
        row = 0
        xs = x.copy()
        for a, b in zip(bounds[:-1], bounds[1:]):
            u0 = u_ext[a]

            def f(t, z, u0=u0):
                mode, u = self._mode_input(z, u0)
                return m.A[mode] @ z + m.B[mode] @ u

            def jac(t, z, u0=u0):
                return m.A[self._mode_input(z, u0)[0]]

            t_eval = [k * h for k in rec_steps if a < k <= b]
            sol = solve_ivp(f, (a * h, b * h), xs, method='Radau', jac=jac, rtol=self.rtol,
                            atol=self.atol, t_eval=t_eval or None, dense_output=False)
            if not sol.success:
                raise RuntimeError(f'reference integration failed: {sol.message}')
            xs = sol.y[:, -1].copy()
            if t_eval:
                for col in range(len(t_eval)):
                    z = sol.y[:, col]
                    mode, u = self._mode_input(z, u0)
                    y_buf[row] = m.C[mode] @ z + m.D[mode] @ u
                    x_rec[row] = z
                    row += 1
        x[:] = xs
        mode_buf[:] = 0


