"""Fast batch simulator of the full nonlinear hybrid axis.

Continuous part (counter-torque card, MCC PI + amplifier, armature,
mechanics) discretised exactly at step h per mode (:mod:`gmrt_sim.analog`),
stepped by the compiled kernel (:mod:`gmrt_common.kernel`) with friction,
saturations and backlash; the digital controller (position loop or LQG)
runs every T = 0.1 s in Python, with the DAC and the encoder between them.

    sim = Simulator(load_params('config/azimuth.yaml'))
    res = sim.run(Scenario(duration=600, reference=Ramp(), initial='tracking'))
    res.signal('theta_c')
"""
from __future__ import annotations

import dataclasses
import math
from typing import Any, Callable

import numpy as np

from gmrt_common.axis_params import AxisParams
from gmrt_position_loop.commands import Hold, Zero
from gmrt_common.quantizers import encoder
from gmrt_sim.analog import AnalogModel
from gmrt_plant.mechanics import backlash_stiffness
from gmrt_velocity_loop.bandwidth import effective
from gmrt_velocity_loop.current_loop import dc_gain, v5_limit, v_cmd_limit, v_ref_limit
from gmrt_common.kernel import Config, advance

__all__ = ['Scenario', 'Result', 'Simulator', 'ProgressFn']

ProgressFn = Callable[[float], None]


@dataclasses.dataclass
class Scenario:
    """What drives one run.

    reference: position reference theta_ref(t) (rad) for the controller.
    test_input: signal (V) at the velocity-loop test input, added after the DAC.
    wind: wind torque tau_w(t) (N m) on the controlled inertia.
    controller: 'position_loop', 'lqg' (at lqg.rate), 'none' (DAC output held at 0: velocity-loop
        tests), or an object with ``step(t, theta_ref, meas) -> volts`` and optionally a period
        ``T`` (s; default position_loop.T).
    initial: 'rest' (everything zero, dish at theta0) or 'tracking' (steady state of a
        ramp of reference.rate, the position loop in equilibrium).
    record_every: period (s) of the recorded analog outputs (a multiple of h).
    """

    duration: float
    reference: Callable = dataclasses.field(default_factory=Hold)
    test_input: Callable = dataclasses.field(default_factory=Zero)
    wind: Callable = dataclasses.field(default_factory=Zero)
    controller: Any = 'position_loop'
    initial: str = 'rest'
    theta0: float = 0.0
    record_every: float = 0.01


@dataclasses.dataclass
class Result:
    """Recorded run. Analog outputs at `t` (s); controller ticks at `t_tick` (s)."""

    t: np.ndarray
    outputs: np.ndarray          # (len(t), len(OUTPUTS))
    states: np.ndarray           # (len(t), n_states)
    state_names: tuple[str, ...]
    t_tick: np.ndarray
    theta_ref: np.ndarray        # rad at ticks
    encoder: np.ndarray          # rad at ticks
    demand: np.ndarray           # V, DAC output at ticks
    test_input: np.ndarray       # V at t
    wind: np.ndarray             # N m at t
    output_names: tuple[str, ...] = ()

    def signal(self, name: str) -> np.ndarray:
        """An analog output (see gmrt_sim.analog.OUTPUTS) or a state by name, at `t`."""
        if name in self.output_names:
            return self.outputs[:, self.output_names.index(name)]
        for i, s in enumerate(self.state_names):
            if s == name or s.endswith('_' + name):
                return self.states[:, i]
        raise KeyError(f'no signal {name!r}; outputs: {", ".join(self.output_names)}; '
                       f'states: {", ".join(self.state_names)}')


class Simulator:
    """Batch simulator of one axis for a parameter set."""

    def __init__(self, p: AxisParams, h: float | None = None, model: AnalogModel | None = None):
        """`model`: an already built AnalogModel of effective(p) (callers that cache models, e.g. the doctor)."""
        self.params = p
        self.p = effective(p)
        self.model = AnalogModel.build(self.p, h) if model is None else model
        self.h = self.model.h
        self.cfg = self._config()
        m = self.model
        self._ix = {name: m.state_index(name) for name in ('omega_m', 'I_a', 'z', 'w')}

    # ------------------------------------------------------------------ setup
    def _config(self) -> Config:
        """Kernel channels from the topology: friction per motor, clamp and saturation per drive,
        backlash per mesh (the pair splits friction and mesh stiffness between its two halves)."""
        p, m = self.p, self.model
        top = m.topology
        share = 1.0 / len(top.friction)
        cfg = Config()
        e = p.effects
        if e.coulomb_friction.enabled and (e.coulomb_friction.T_c > 0 or e.coulomb_friction.T_s > 0):
            for state, inp in top.friction:
                cfg.friction(e.coulomb_friction.T_c * share, e.coulomb_friction.T_s * share,
                             m.state_index(state), m.input_index(inp), e.coulomb_friction.w_s)
        cs = e.current_saturation
        limit_out = {'current_loop': 'V_ref_free', 'armature': 'I_a_free'}.get(cs.at, 'V_cmd_free') \
            if cs.enabled else 'V_cmd_free'
        dcg = dc_gain(p.current_loop)
        for k, (out, inp) in enumerate(top.clamp):
            lim = v_ref_limit(p) if out == 'V_ref_free' else cs.I_max if out == 'I_a_free' else \
                e.torque_saturation.I_sat if out == 'I_kt_free' else e.brush_drop.V_b if out == 'V_br_free' else \
                v_cmd_limit(p)
            kw = {}
            if cs.enabled and out == limit_out and (cs.foldback > 0.0 or cs.soft):
                # the current limit's own shape (a speed foldback, a soft knee), in command volts
                # (in amperes for the armature limiter, which compares the current itself)
                per = 1.0 if out == 'I_a_free' else 1.0 / dcg
                kw = dict(fold=cs.foldback * per, floor=cs.floor * per, soft=cs.soft, knee=cs.soft_knee,
                          i_omega=m.state_index(top.friction[k if k < len(top.friction) else 0][0]))
            cfg.clamp(lim, m.output_index(out), m.input_index(inp), **kw)
        for state, out in top.sat:
            cfg.saturation(v5_limit(p.current_loop), m.state_index(state), m.output_index(out))
        if e.backlash.enabled and e.backlash.width > 0 and p.sim.load == 'antenna':
            for out, inp in top.backlash:
                cfg.backlash(e.backlash.width, backlash_stiffness(p.mechanics, e.backlash.at) * share,
                             m.output_index(out),
                             m.input_index(inp))
        if top.feedback is not None:
            steps = max(int(round(e.delay.seconds / self.h)), 1)
            cfg.delayed_feedback(steps, m.output_index(top.feedback[0]), m.input_index(top.feedback[1]))
        return cfg

    @property
    def T(self) -> float:
        """The classical position loop's period (s)."""
        return self.p.position_loop.T

    def steps_per_tick(self, T: float | None = None) -> int:
        T = self.T if T is None else T
        n = T / self.h
        if abs(n - round(n)) > 1e-6:
            raise ValueError(f'the controller period ({T} s) must be a whole multiple of sim.h ({self.h} s)')
        return int(round(n))

    def tracking_state(self, rate: float, theta0: float, tau_w: float = 0.0) -> tuple[np.ndarray, float]:
        """Steady state of the analog part moving at dish rate `rate` (rad/s) with theta_c = theta0.

        Returns (x, V_d): the state and the demand (V) that holds it.
        """
        p, m = self.p, self.model
        A, B = self._closed(m.A[0], m.B[0], m.C[0], m.D[0])
        n = A.shape[0]
        xdot = np.zeros(n)
        for name, ratio in self._gear_ratios().items():
            xdot[m.state_index(name)] = rate * ratio
        anchor = 'theta_c' if p.sim.load == 'antenna' else 'theta_m'
        u = self._base_input()
        u[m.input_index('tau_w')] = tau_w
        fr = p.effects.coulomb_friction
        if fr.enabled and rate != 0.0:
            T = fr.T_c
            if fr.w_s > 0.0:
                w = rate * self._gear_ratios().get('mechanics_theta_m', self._gear_ratios().get('theta_m', 1.0))
                T = fr.T_c + (fr.T_s - fr.T_c) * math.exp(-(w / fr.w_s) ** 2)
            for _, inp in m.topology.friction:
                u[m.input_index(inp)] = -T / len(m.topology.friction) * math.copysign(1.0, rate)
        M = np.zeros((n + 1, n + 1))
        M[:n, :n] = A
        M[:n, n] = B[:, m.input_index('V_d')]
        M[n, m.state_index(anchor)] = 1.0
        rhs = np.concatenate([xdot - B @ u, [theta0]])
        sol = np.linalg.lstsq(M, rhs, rcond=None)[0]
        return sol[:n], float(sol[n])

    def _closed(self, A, B, C, D):
        """(A, B) with the delayed feedback closed (steady states: the delayed signal equals its source)."""
        fb = self.model.topology.feedback
        if fb is None:
            return A, B
        m = self.model
        o, i = m.output_index(fb[0]), m.input_index(fb[1])
        bf = B[:, i:i + 1]
        d = D[o].copy()
        d[i] = 0.0
        return A + bf @ C[o:o + 1], B + bf @ d[None, :]

    def _gear_ratios(self) -> dict[str, float]:
        """Angle of each position state per radian of axis angle, for rigid motion."""
        p, m = self.p, self.model
        if p.sim.load != 'antenna':
            return {'theta_m': 1.0}
        n, ns = p.mechanics.N, p.mechanics.N_s
        out = {'mechanics_theta_c': 1.0, 'mechanics_theta_uc': 1.0}
        for suffix in ([''] if m.topology is not None and m.topology.name.startswith('equivalent') else ['_a', '_b']):
            out[f'mechanics_theta_m{suffix}'] = n * ns
            out[f'mechanics_theta_g{suffix}'] = ns
        return out

    def _base_input(self) -> np.ndarray:
        """Inputs that stay constant through a run (the pair's counter-torque bias)."""
        m = self.model
        u = np.zeros(len(m.inputs))
        if 'V_bias' in m.inputs:
            u[m.input_index('V_bias')] = m.pair_bias_volts()
        return u

    # -------------------------------------------------------------------- run
    def run(self, sc: Scenario, progress: ProgressFn | None = None) -> Result:
        p, m = self.p, self.model
        h = self.h
        ctrl = self._controller(sc.controller)
        T = float(getattr(ctrl, 'T', self.T))        # a controller may run at its own rate (LQG: lqg.rate)
        nt = self.steps_per_tick(T)
        n_ticks = int(math.ceil(sc.duration / T - 1e-9))
        n_steps = n_ticks * nt
        rec = max(1, int(round(sc.record_every / h)))
        if nt % rec:
            raise ValueError(f'record_every ({sc.record_every} s) must divide the controller period ({T} s)')
        rows_per_tick = nt // rec

        t_fine = np.arange(1, n_steps + 1) * h          # time at the END of each step
        t_start = t_fine - h                             # input held over [t_start, t_fine)
        test = np.asarray(sc.test_input(t_start), dtype=float) * np.ones(n_steps)
        wind = np.asarray(sc.wind(t_start), dtype=float) * np.ones(n_steps)

        q = p.effects.quantization
        ss = p.effects.speed_saturation
        dl = p.effects.delay
        d_steps = int(round(dl.seconds / h)) if dl.enabled and dl.at == 'demand' else 0
        demand_hist = np.zeros(n_steps + 1)

        x = np.zeros(m.A.shape[1])
        i_theta = m.state_index('theta_c' if p.sim.load == 'antenna' else 'theta_m')
        if sc.initial == 'tracking':
            rate = getattr(sc.reference, 'rate', 0.0)
            x, vd0 = self.tracking_state(rate, sc.theta0 if not hasattr(sc.reference, 'start')
                                         else sc.reference(0.0), float(sc.wind(0.0)))
            if ctrl is not None and hasattr(ctrl, 'reset_from'):
                th = float(x[i_theta])
                ctrl.reset_from(0.0, float(sc.reference(0.0)), self._meas(x, th, q), vd0)
        elif sc.initial == 'rest':
            for name, ratio in self._gear_ratios().items():
                x[m.state_index(name)] = sc.theta0 * ratio
        else:
            raise ValueError(f"Scenario.initial must be 'rest' or 'tracking', got {sc.initial!r}")
        fb = m.topology.feedback
        if fb is not None:      # the delayed signal before t = 0: its source at the initial state
            u0 = self._base_input()
            if sc.initial == 'tracking':
                u0[m.input_index('V_d')] = vd0
            o = m.output_index(fb[0])
            self.cfg.reset(float(m.C[0][o] @ x + m.D[0][o] @ u0))

        n_out = len(m.outputs)
        outputs = np.zeros((n_ticks * rows_per_tick, n_out))
        states = np.zeros((n_ticks * rows_per_tick, x.size))
        t_tick = np.arange(n_ticks) * T
        theta_ref = np.asarray(sc.reference(t_tick), dtype=float) * np.ones(n_ticks)
        enc = np.zeros(n_ticks)
        dem = np.zeros(n_ticks)
        u_ext = np.tile(self._base_input(), (nt, 1))
        y_buf = np.zeros((rows_per_tick, n_out))
        mode_buf = np.zeros(nt, dtype=np.int64)
        x_rec = np.zeros((rows_per_tick, x.size))
        iu_vd, iu_w = m.input_index('V_d'), m.input_index('tau_w')
        vmax = ss.V_max

        if ctrl is None and progress is None and type(self)._advance is Simulator._advance:
            # open loop (velocity-loop tests): no digital loop between ticks, one kernel call
            total = np.clip(test, -vmax, vmax) if ss.enabled else test
            u_all = np.tile(self._base_input(), (n_steps, 1))
            if d_steps < n_steps:
                u_all[d_steps:, iu_vd] = total[:n_steps - d_steps]
            u_all[:, iu_w] = wind
            th0 = float(x[i_theta])
            advance(x, u_all, m.Phi, m.Gam, m.C, m.D, self.cfg.cfg, self.cfg.idx, outputs, states, rec,
                    np.zeros(n_steps, dtype=np.int64), self.cfg.fb, self.cfg.fbpos)
            th = np.r_[th0, states[rows_per_tick - 1:-1:rows_per_tick, i_theta]] if n_ticks > 1 else np.array([th0])
            enc[:] = [encoder(float(v), q.encoder_bits, q.enabled) for v in th[:n_ticks]]
            t_rec = (np.arange(n_ticks * rows_per_tick) + 1) * rec * h
            return Result(t=t_rec, outputs=outputs, states=states, state_names=m.states, t_tick=t_tick,
                          theta_ref=theta_ref, encoder=enc, demand=dem,
                          test_input=test[rec - 1::rec].copy(), wind=wind[rec - 1::rec].copy(),
                          output_names=m.outputs)

        for j in range(n_ticks):
            th = float(x[i_theta])
            enc[j] = encoder(th, q.encoder_bits, q.enabled)
            if ctrl is None:
                vd = 0.0
            else:
                vd = float(ctrl.step(t_tick[j], theta_ref[j], self._meas(x, enc[j], q)))
            dem[j] = vd
            k0 = j * nt
            total = vd + test[k0:k0 + nt]
            if ss.enabled:
                np.clip(total, -vmax, vmax, out=total)
            demand_hist[k0 + 1:k0 + nt + 1] = total
            lo = k0 + 1 - d_steps
            src = demand_hist[max(lo, 0):lo + nt] if lo + nt > 0 else np.zeros(0)
            u_ext[:, iu_vd] = 0.0
            u_ext[nt - src.size:, iu_vd] = src
            u_ext[:, iu_w] = wind[k0:k0 + nt]
            self._advance(x, u_ext, y_buf, x_rec, rec, mode_buf)
            outputs[j * rows_per_tick:(j + 1) * rows_per_tick] = y_buf
            states[j * rows_per_tick:(j + 1) * rows_per_tick] = x_rec
            if progress is not None and (j % 50 == 0 or j == n_ticks - 1):
                progress((j + 1) / n_ticks)

        t_rec = (np.arange(n_ticks * rows_per_tick) + 1) * rec * h
        return Result(t=t_rec, outputs=outputs, states=states, state_names=m.states, t_tick=t_tick,
                      theta_ref=theta_ref, encoder=enc, demand=dem,
                      test_input=test[rec - 1::rec].copy(), wind=wind[rec - 1::rec].copy(),
                      output_names=m.outputs)

    def _advance(self, x, u_ext, y_buf, x_rec, rec, mode_buf) -> None:
        """Advance `x` in place over the rows of `u_ext` (one controller interval)."""
        m = self.model
        advance(x, u_ext, m.Phi, m.Gam, m.C, m.D, self.cfg.cfg, self.cfg.idx, y_buf, x_rec, rec, mode_buf,
                self.cfg.fb, self.cfg.fbpos)

    def _controller(self, spec):
        if spec is None or spec == 'none':
            return None
        if isinstance(spec, str):
            from gmrt_common import controllers
            try:
                return controllers.make(spec, self.p)
            except controllers.ControllerNotFound as exc:
                raise ValueError(f"Scenario.controller: {exc}; or pass 'none' or a controller object") from None
        return spec

    def _meas(self, x: np.ndarray, enc: float, q) -> dict:
        """What the controller may measure at a tick."""
        ix = self._ix
        return {'encoder': enc,
                'tacho': self.p.motor.k_tacho * float(x[ix['omega_m']]),
                'I_a': float(x[ix['I_a']]),
                'z': float(x[ix['z']]),
                'w': float(x[ix['w']])}
