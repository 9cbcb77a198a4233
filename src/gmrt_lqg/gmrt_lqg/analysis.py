"""The sampled loop: the discrete LQG controller closed around a ZOH plant.

Two plants: the design model itself (eq 3.16) and the project's full analog model
(gmrt_sim.analog: counter-torque card, MCC current PI + SCR amplifier, armature,
mechanics; the linear mode, no clamps) - the second shows what the current-loop
simplification (kf) costs. Both are discretised exactly (ZOH) at the controller's T,
so the closed-loop poles and margins are those of the sampled loop at the ticks.

Margins are taken with the loop broken at the plant input (the DAC output).
"""
from __future__ import annotations

import dataclasses

import numpy as np

from gmrt_common.axis_params import AxisParams
from gmrt_lqg.discrete import DiscreteDesign, discrete_design, zoh
from gmrt_lqg.metrics import Margins, bandwidth, frequency_grid, margins

__all__ = ['Plant', 'design_plant', 'analog_plant', 'controller_matrices', 'SampledLoop', 'sampled_loop',
           'rate_study', 'RATES', 'closed_loop_matrices', 'ClassicalLoop', 'classical_loop']

#: candidate controller rates (Hz) for the rate study
RATES = (5.0, 10.0, 20.0, 25.0, 50.0, 100.0)


@dataclasses.dataclass(frozen=True)
class Plant:
    """Continuous plant: inputs [V demand, tau_w], outputs [omega_m, theta_c, z]."""

    name: str
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray


def design_plant(d: DiscreteDesign) -> Plant:
    m = d.model
    return Plant('design model (eq 3.16)', m.A, np.hstack([m.B, m.Bw]), m.C)


def analog_plant(p: AxisParams) -> Plant:
    """The linear analog model of gmrt_sim (clamps open, no friction); z is the card's lag state."""
    from gmrt_sim.analog import INPUTS, OUTPUTS, analog_system
    sys = analog_system(p)
    A, B, C = np.asarray(sys.A), np.asarray(sys.B), np.asarray(sys.C)
    states = list(sys.state_labels)
    iz = next(i for i, s in enumerate(states) if s.endswith('_z') or s == 'z')
    cz = np.zeros((1, A.shape[0]))
    cz[0, iz] = 1.0
    Cy = np.vstack([C[OUTPUTS.index('omega_m')], C[OUTPUTS.index('theta_c')], cz])
    Bu = B[:, [INPUTS.index('V_d'), INPUTS.index('tau_w')]]
    return Plant('analog model (gmrt_sim, current loop included)', A, Bu, Cy)


def controller_matrices(d: DiscreteDesign):
    """Linear controller (no limit): state [x-, xi] (xi only with integral action), inputs
    y (3) and v (2), output u. Returns (Ak, Bky, Bkv, Ck, Dky, Dkv).
    """
    n = d.Phi.shape[0]
    IMC = np.eye(n) - d.M @ d.C
    K1, Ki, K2 = d.K1, d.Ki, d.K2
    nk = n + (1 if d.integral else 0)
    Ck = np.zeros((1, nk))
    Ck[0, :n] = K1 @ IMC
    if d.integral:
        Ck[0, n] = Ki[0, 0]
    Dky = K1 @ d.M
    Dkv = K2
    Ak = np.zeros((nk, nk))
    Ak[:n, :] = d.Gamma @ Ck
    Ak[:n, :n] += d.Phi @ IMC
    if d.integral:
        Ak[n, n] = 1.0
    Bky = np.zeros((nk, 3))
    Bky[:n] = d.Phi @ d.M + d.Gamma @ Dky
    Bkv = np.zeros((nk, 2))
    Bkv[:n] = d.Gamma @ Dkv
    if d.integral:
        Bky[n, 1] = d.T
        Bkv[n, 0] = -d.T
    return Ak, Bky, Bkv, Ck, Dky, Dkv


@dataclasses.dataclass(frozen=True)
class SampledLoop:
    """Closed-loop poles (z), spectral radius, margins at the plant input, bandwidth (Hz)."""

    plant: str
    rate: float
    poles: np.ndarray
    spectral_radius: float
    margins: Margins
    bandwidth_hz: float

    @property
    def stable(self) -> bool:
        return self.spectral_radius < 1.0

    def text(self) -> str:
        return (f'{self.rate:g} Hz on the {self.plant}: {"stable" if self.stable else "UNSTABLE"} '
                f'(spectral radius {self.spectral_radius:.6f}), {self.margins.text()}, '
                f'bandwidth {self.bandwidth_hz:.2f} Hz')


def closed_loop_matrices(d: DiscreteDesign, plant: Plant):
    """(Acl, Bv, Bw, Ccl): state [x_plant, x-, xi]; inputs v (2), wind tau_w; rows: omega_m, theta_c, z, u."""
    Phi, G = zoh(plant.A, plant.B, d.T)
    Gu, Gw = G[:, :1], G[:, 1:]
    Cp = plant.C
    Ak, Bky, Bkv, Ck, Dky, Dkv = controller_matrices(d)
    npl, nk = Phi.shape[0], Ak.shape[0]
    Acl = np.block([[Phi + Gu @ Dky @ Cp, Gu @ Ck], [Bky @ Cp, Ak]])
    Bv = np.vstack([Gu @ Dkv, Bkv])
    Bw = np.vstack([Gw, np.zeros((nk, 1))])
    Ccl = np.vstack([np.hstack([Cp, np.zeros((3, nk))]), np.hstack([Dky @ Cp, Ck])])
    Dv = np.vstack([np.zeros((3, 2)), Dkv])
    return Acl, Bv, Bw, Ccl, Dv


def sampled_loop(d: DiscreteDesign, plant: Plant, n_freq: int | None = None) -> SampledLoop:
    """Poles, margins and bandwidth of the sampled loop (`n_freq`: frequency points of the margin
    and bandwidth searches; default 6000 and 4000)."""
    Acl, Bv, _, Ccl, Dv = closed_loop_matrices(d, plant)
    ev = np.linalg.eigvals(Acl)
    # loop at the plant input: L = -K(z) P(z)
    Phi, G = zoh(plant.A, plant.B, d.T)
    Gu = G[:, :1]
    Ak, Bky, _, Ck, Dky, _ = controller_matrices(d)
    npl, nk = Phi.shape[0], Ak.shape[0]
    AL = np.block([[Phi, np.zeros((npl, nk))], [Bky @ plant.C, Ak]])
    BL = np.vstack([Gu, np.zeros((nk, 1))])
    CL = -np.hstack([Dky @ plant.C, Ck])
    f = None if n_freq is None else frequency_grid(d.T, 1e-4, 2e3, n_freq)
    mg = margins(AL, BL, CL, np.zeros((1, 1)), dt=d.T, f_hz=f)
    # theta_ref -> theta_c with omega_ref = 0 (a position step seen by the controller)
    bw = bandwidth(Acl, Bv[:, :1], Ccl[1:2], Dv[1:2, :1] * 0, dt=d.T, n=n_freq or 4000)
    return SampledLoop(plant.name, 1.0 / d.T, ev, float(np.max(np.abs(ev))), mg, bw)


def rate_study(p: AxisParams, rates=RATES, integral: bool | None = None) -> list[tuple[SampledLoop, SampledLoop]]:
    """For each rate: (loop on the design model, loop on the analog model)."""
    ana = analog_plant(p)
    out = []
    for r in rates:
        d = discrete_design(p, r, integral)
        out.append((sampled_loop(d, design_plant(d)), sampled_loop(d, ana)))
    return out


@dataclasses.dataclass(frozen=True)
class ClassicalLoop:
    """The servo computer's sampled position loop (G2 on the x1024 error, DAC counts -> V) around a
    ZOH plant at position_loop.T.

    Closed loop: state [x_plant, x_G2]; inputs theta_ref (rad) and tau_w (N m, held over T);
    ``C`` rows theta_c (rad) and u (V). Open loop ``L`` (AL, BL, CL): broken at the plant input
    (the DAC output), for the margins.
    """

    T: float
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    AL: np.ndarray
    BL: np.ndarray
    CL: np.ndarray

    def margins(self, n_freq: int = 6000) -> Margins:
        return margins(self.AL, self.BL, self.CL, np.zeros((1, 1)), dt=self.T,
                       f_hz=frequency_grid(self.T, 1e-4, 2e3, n_freq))

    def bandwidth_hz(self, n_freq: int = 4000) -> float:
        """-3 dB bandwidth (Hz) of theta_ref -> theta_c."""
        return bandwidth(self.A, self.B[:, :1], self.C[:1], np.zeros((1, 1)), dt=self.T, n=n_freq)


def classical_loop(p: AxisParams, plant: Plant) -> ClassicalLoop:
    """The classical loop of parameter set `p` around `plant` (linear: no DAC or encoder steps)."""
    import scipy.signal
    from gmrt_position_loop.compensator import g2_coefficients
    pl = p.position_loop
    co = g2_coefficients(pl)
    Ag, Bg, Cg, Dg = scipy.signal.tf2ss(co.b, co.a)
    q = p.effects.quantization
    volts_per_code = pl.dac_range / (1 << (q.dac_bits - 1))
    k = np.degrees(1.0) * pl.error_scale * volts_per_code       # V (per code) per rad of error
    Phi, G = zoh(plant.A, plant.B, pl.T)
    Gu, Gw = G[:, :1], G[:, 1:2]
    ct_ = plant.C[1:2]                                            # theta_c row
    ng = Ag.shape[0]
    # u = k (Cg xg + Dg e), e = r - theta_c; xg+ = Ag xg + Bg e
    A = np.block([[Phi - Gu @ (k * Dg) @ ct_, Gu @ (k * Cg)], [-Bg @ ct_, Ag]])
    B = np.block([[Gu * (k * Dg[0, 0]), Gw], [Bg, np.zeros((ng, 1))]])
    C = np.vstack([np.hstack([ct_, np.zeros((1, ng))]), np.hstack([-k * Dg[0, 0] * ct_, k * Cg])])
    D = np.array([[0.0, 0.0], [k * Dg[0, 0], 0.0]])
    # open loop at the DAC output: u_in -> plant -> theta_c -> k G2 -> (fed back negatively)
    npl = Phi.shape[0]
    AL = np.block([[Phi, np.zeros((npl, ng))], [Bg @ ct_, Ag]])
    BL = np.vstack([Gu, np.zeros((ng, 1))])
    CL = np.hstack([k * Dg[0, 0] * ct_, k * Cg])
    return ClassicalLoop(pl.T, A, B, C, D, AL, BL, CL)
