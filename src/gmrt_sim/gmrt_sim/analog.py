"""The continuous (analog) part of one axis, assembled from the component blocks.

Counter-torque card -> MCC PI + SCR amplifier -> armature -> mechanics, with
the tacho feeding back; everything between the DAC and the encoder. The
assembly is linear in each *mode* of its piecewise-linear elements:

* clamp     the current command sits on the current limit (one per motor; a
            second channel when the limit acts inside the MCC card,
            ``effects.current_saturation.at: current_loop``, or is the
            amplifier's own limiter on the armature current, ``at: armature``:
            above I_max the amplifier's voltage is cut back by
            ``armature_gain`` (V/A) per ampere of excess current)
  and a channel on the armature current when the motor's torque constant
            saturates (``effects.torque_saturation``: above I_sat the torque
            rises by ``slope`` K_t per ampere)
  and a channel on the brush drop (``effects.brush_drop``): below I_knee
            the brushes are a resistance V_b / I_knee, above it a constant
            drop +-V_b between the amplifier's output E_a and the armature
* saturated the amplifier output E_a sits on +-E_max, v5 held (one per motor)
* gap       the pinion is inside the backlash dead band (one per mesh)

A transport delay inside the loop (``effects.delay.at``: ``tacho``, the tacho
feedback into the card; ``current_command``, the card's output to the MCC
card) cuts that connection: the delayed signal becomes the input ``V_fb``,
fed from its source output by the kernel's delayed-feedback channel
(:attr:`Topology.feedback`).

Two topologies: ``equivalent`` (the seed's single equivalent motor, section
2.1) and ``pair`` (the two counter-torqued motors A and B kept apart, each
with its own current loop, tacho and mesh; the counter-torque card adds a
bias +-V_bias to their commands). :func:`analog_system` returns the
python-control system of one mode; :class:`AnalogModel` holds all modes,
their exact (zero-order-hold) discretisation at step h, and the channel
indices the kernel needs.
"""
from __future__ import annotations

import dataclasses

import control as ct
import numpy as np

from gmrt_common.axis_params import AxisParams
from gmrt_common.discrete import discretize
from gmrt_common.params import replace
from gmrt_plant.mechanics import mechanics_block, mechanics_pair_block, motor_only_block
from gmrt_plant.motor import armature_block
from gmrt_velocity_loop.current_loop import dc_gain, mcc_block
from gmrt_velocity_loop.velocity_loop import ct_card_block

__all__ = ['INPUTS', 'OUTPUTS', 'Topology', 'topology', 'structure', 'analog_system', 'AnalogModel', 'mode_index',
           'N_MODES']

#: equivalent-motor inputs: demand (V), friction torque, wind torque, backlash offset (N m), V_cmd hold (V)
INPUTS = ('V_d', 'tau_f', 'tau_w', 'tau_bl', 'V_cmd_hold')
#: equivalent-motor outputs (the pair adds the B side and per-motor currents; I_a is the total)
OUTPUTS = ('omega_m', 'theta_c', 'I_a', 'V_cmd', 'V_cmd_free', 'E_a', 'dv5_free', 'V_tacho', 'delta_mesh')
PAIR_EXTRA_OUTPUTS = ('omega_m_b', 'I_a_a', 'I_a_b', 'V_cmd_b', 'V_cmd_b_free', 'E_a_b', 'dv5_free_b',
                      'V_tacho_b', 'delta_mesh_b')
PAIR_INPUTS = ('V_d', 'tau_f_a', 'tau_f_b', 'tau_w', 'tau_bl_a', 'tau_bl_b', 'V_hold_a', 'V_hold_b', 'V_bias')
N_MODES = 8  # equivalent topology


@dataclasses.dataclass(frozen=True)
class Topology:
    """Signal names of one topology and its switching channels (names of states, outputs, inputs)."""

    name: str
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    clamp: tuple[tuple[str, str], ...]       # (free command output, hold input)
    sat: tuple[tuple[str, str], ...]         # (v5 state, dv5_free output)
    backlash: tuple[tuple[str, str], ...]    # (mesh twist output, offset input)
    friction: tuple[tuple[str, str], ...]    # (motor speed state, friction input)
    feedback: tuple[str, str] | None = None  # (delayed source output, input it feeds)

    @property
    def n_bits(self) -> int:
        return len(self.clamp) + len(self.sat) + len(self.backlash)

    def flags(self, mode: int) -> tuple[tuple[bool, ...], tuple[bool, ...], tuple[bool, ...]]:
        nc, ns = len(self.clamp), len(self.sat)
        bits = [bool(mode >> i & 1) for i in range(self.n_bits)]
        return tuple(bits[:nc]), tuple(bits[nc:nc + ns]), tuple(bits[nc + ns:])


EQUIVALENT = Topology('equivalent', INPUTS, OUTPUTS,
                      clamp=(('V_cmd_free', 'V_cmd_hold'),), sat=(('mcc_v5', 'dv5_free'),),
                      backlash=(('delta_mesh', 'tau_bl'),), friction=(('mechanics_omega_m', 'tau_f'),))
PAIR = Topology('pair', PAIR_INPUTS, OUTPUTS + PAIR_EXTRA_OUTPUTS,
                clamp=(('V_cmd_free', 'V_hold_a'), ('V_cmd_b_free', 'V_hold_b')),
                sat=(('mcc_a_v5', 'dv5_free'), ('mcc_b_v5', 'dv5_free_b')),
                backlash=(('delta_mesh', 'tau_bl_a'), ('delta_mesh_b', 'tau_bl_b')),
                friction=(('mechanics_omega_m_a', 'tau_f_a'), ('mechanics_omega_m_b', 'tau_f_b')))


def _inner_limit(p: AxisParams) -> bool:
    cs = p.effects.current_saturation
    return bool(cs.enabled and cs.at == 'current_loop')


def _armature_limit(p: AxisParams) -> bool:
    cs = p.effects.current_saturation
    return bool(cs.enabled and cs.at == 'armature')


def _torque_saturation(p: AxisParams) -> bool:
    ts = p.effects.torque_saturation
    return bool(ts.enabled and ts.slope < 1.0)


def _loop_delay(p: AxisParams) -> str | None:
    """'tacho' or 'current_command' when a transport delay acts inside the loop, else None."""
    d = p.effects.delay
    return d.at if d.enabled and d.seconds > 0.0 and d.at in ('tacho', 'current_command') else None


def _brush_drop(p: AxisParams) -> bool:
    bd = p.effects.brush_drop
    return bool(bd.enabled and bd.V_b > 0.0)


def structure(p: AxisParams) -> tuple[bool, bool, bool, str | None, bool]:
    """What of `p` changes the analog model's structure: a current limit inside the MCC card, the
    armature limiter, the torque saturation, the place of a delay inside the loop (or None), the
    brush drop."""
    return _inner_limit(p), _armature_limit(p), _torque_saturation(p), _loop_delay(p), _brush_drop(p)


def topology(p: AxisParams) -> Topology:
    if p.sim.motors == 'pair':
        if p.sim.load != 'antenna':
            raise ValueError("sim.motors: 'pair' needs sim.load: antenna (the two motors share the bull gear)")
        if p.effects.backlash.enabled and p.effects.backlash.at != 'mesh':
            raise ValueError("sim.motors: 'pair' models the backlash in the two meshes only "
                             "(effects.backlash.at: mesh)")
        if any(structure(p)):
            raise ValueError("sim.motors: 'pair' models the current limit on the current command and the delay on "
                             "the demand only (effects.current_saturation.at: command, effects.delay.at: demand), "
                             "a constant torque constant and no brush drop")
        return PAIR
    inner, arm, kt, dl, br = structure(p)
    if not inner and not arm and not kt and not dl and not br:
        return EQUIVALENT
    inputs = INPUTS + (('V_ref_hold',) if inner else ()) + (('I_a_hold',) if arm else ()) + \
        (('I_kt_hold',) if kt else ()) + (('V_fb',) if dl else ()) + (('V_br_hold',) if br else ())
    outputs = OUTPUTS + (('V_ref_free',) if inner else ()) + (('I_a_free',) if arm else ()) + \
        (('I_kt_free',) if kt else ()) + (('V_br_free',) if br else ())
    clamp = EQUIVALENT.clamp + ((('V_ref_free', 'V_ref_hold'),) if inner else ()) + \
        ((('I_a_free', 'I_a_hold'),) if arm else ()) + ((('I_kt_free', 'I_kt_hold'),) if kt else ()) + \
        ((('V_br_free', 'V_br_hold'),) if br else ())
    fb = None if not dl else (('V_tacho', 'V_fb') if dl == 'tacho' else ('V_cmd', 'V_fb'))
    name = 'equivalent' + ('+inner_limit' if inner else '') + ('+armature_limit' if arm else '') + \
        ('+torque_saturation' if kt else '') + (f'+{dl}_delay' if dl else '') + ('+brush_drop' if br else '')
    return Topology(name, inputs, outputs, clamp=clamp, sat=EQUIVALENT.sat, backlash=EQUIVALENT.backlash,
                    friction=EQUIVALENT.friction, feedback=fb)


def mode_index(clamped: bool, saturated: bool, gap: bool) -> int:
    """Mode index of the equivalent topology."""
    return int(clamped) | (int(saturated) << 1) | (int(gap) << 2)


def _tacho(k: float, speed: str, out: str, name: str) -> ct.StateSpace:
    return ct.ss([], [], [], [[k]], inputs=[speed], outputs=[out], name=name)


def _relabel(sys: ct.StateSpace, inputs=None, outputs=None, name=None) -> ct.StateSpace:
    return ct.ss(sys.A, sys.B, sys.C, sys.D, states=list(sys.state_labels),
                 inputs=list(inputs or sys.input_labels), outputs=list(outputs or sys.output_labels),
                 name=name or sys.name)


def _equivalent(p, clamped, saturated, gap, open_tacho):
    inner, arm, kt, dl, br = structure(p)
    if p.sim.load == 'antenna':
        mech = mechanics_block(p.mechanics, p.motor, engaged=not gap[0], backlash_at=p.effects.backlash.at)
        theta = 'theta_c'
    else:
        mech = motor_only_block(p.motor)
        mech = ct.ss(mech.A, mech.B, np.vstack([mech.C, np.zeros((1, 2))]), np.zeros((3, 4)),
                     states=['theta_m', 'omega_m'], inputs=list(mech.input_labels),
                     outputs=['theta_m', 'omega_m', 'delta_mesh'], name='mechanics')
        theta = 'theta_m'
    card = ct_card_block(p.velocity_loop, clamped=clamped[0])
    top = topology(p)
    inputs = list(top.inputs)
    if open_tacho:
        if dl:
            raise ValueError('open_tacho: the velocity loop is already cut by a delay inside it (effects.delay.at)')
        card = _relabel(card, inputs=['V_d', 'V_tacho_fb', 'V_cmd_hold'])
        inputs.append('V_tacho_fb')
    elif dl == 'tacho':
        card = _relabel(card, inputs=['V_d', 'V_fb', 'V_cmd_hold'])
    mcc = mcc_block(p.current_loop, saturated=saturated[0])
    arm_blk = armature_block(p.motor)
    if kt:
        # magnetic saturation: above I_sat the torque rises by slope K_t per ampere,
        # tau = K_t (slope I_a + (1 - slope) I_hold), I_hold = +-I_sat (continuous at I_sat)
        arm_blk = _relabel(arm_blk, outputs=['I_a', 'tau_lin'])
        ts, Kt = p.effects.torque_saturation, p.motor.K_t
        kc = int(inner) + int(arm) + 1                       # its clamp channel
        D = np.array([[ts.slope, 0.0, (1.0 - ts.slope) * Kt], [0.0, 1.0, 0.0]]) if clamped[kc] else \
            np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
        # inputs: tau_lin (= K_t I_a), I_a, I_kt_hold
        blocks_kt = ct.ss([], [], [], D, inputs=['tau_lin', 'I_a', 'I_kt_hold'], outputs=['tau_m', 'I_kt_free'],
                          name='torque_saturation')
    if br:
        # the brushes between the amplifier (E_a) and the armature: a resistance R_b = V_b / I_knee
        # below the knee, a constant drop +-V_b (the hold input) above it; V_br_free = R_b I_a
        R_b = p.effects.brush_drop.V_b / p.effects.brush_drop.I_knee
        D = np.array([[1.0, 0.0, -1.0], [0.0, R_b, 0.0]]) if clamped[-1] else \
            np.array([[1.0, -R_b, 0.0], [0.0, R_b, 0.0]])
        brushes = ct.ss([], [], [], D, inputs=['E_a', 'I_a', 'V_br_hold'], outputs=['E_arm', 'V_br_free'],
                        name='brushes')
        arm_blk = _relabel(arm_blk, inputs=['E_arm', 'omega_m'])
    blocks = [mech, arm_blk, card, _tacho(p.motor.k_tacho, 'omega_m', 'V_tacho', 'tacho')] + \
        ([brushes] if br else [])
    if kt:
        blocks.append(blocks_kt)
    ref = 'V_fb' if dl == 'current_command' else 'V_cmd'        # what reaches the MCC card
    if inner:
        # the limit acts inside the MCC card, on its current reference: the card's output
        # (cmd A, measured) is clamped only by its own op-amp rail
        D = np.array([[0.0, 1.0], [1.0, 0.0]]) if clamped[1] else np.array([[1.0, 0.0], [1.0, 0.0]])
        blocks.append(ct.ss([], [], [], D, inputs=[ref, 'V_ref_hold'], outputs=['V_ref', 'V_ref_free'],
                            name='mcc_limit'))
        ref = 'V_ref'
    if arm:
        # the amplifier's own limiter: above I_max its output is cut back by G (V/A) per ampere of excess,
        # E_a = E_amp - G (I_a - I_hold), I_hold = +-I_max (continuous where the limiter engages)
        G = p.effects.current_saturation.armature_gain
        D = np.array([[1.0, -G, G], [0.0, 1.0, 0.0]]) if clamped[1] else np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
        blocks.append(ct.ss([], [], [], D, inputs=['E_amp', 'I_a', 'I_a_hold'], outputs=['E_a', 'I_a_free'],
                            name='armature_limit'))
        mcc = _relabel(mcc, outputs=['E_amp', 'dv5_free'])
    blocks.append(_relabel(mcc, inputs=[ref, 'I_a']) if ref != 'V_cmd' else mcc)
    outlist = ['omega_m', theta, 'I_a', 'V_cmd', 'V_cmd_free', 'E_a', 'dv5_free', 'V_tacho', 'delta_mesh']
    outlist += ['V_ref_free'] if inner else []
    outlist += ['I_a_free'] if arm else []
    outlist += ['I_kt_free'] if kt else []
    outlist += ['V_br_free'] if br else []
    return blocks, inputs, outlist, list(top.outputs)


def _pair_motor(p: AxisParams) -> AxisParams:
    """Per-motor parameters of the pair: each motor is half of the seed's equivalent motor."""
    return replace(p, {'motor.R_m': 2 * p.motor.R_m, 'motor.L_a': 2 * p.motor.L_a,
                       'current_loop.R_shunt': 2 * p.current_loop.R_shunt}, source='pair split')


def _pair(p, clamped, saturated, gap, open_tacho):
    if open_tacho:
        raise ValueError('open_tacho is available for the equivalent topology only')
    q = _pair_motor(p)
    blocks = [mechanics_pair_block(p.mechanics, p.motor, not gap[0], not gap[1])]
    for k, s in enumerate('ab'):
        arm = armature_block(q.motor, name=f'armature_{s}')
        blocks.append(ct.ss(arm.A, arm.B, arm.C, arm.D, states=['I_a'], inputs=[f'E_a_{s}', f'omega_m_{s}'],
                            outputs=[f'I_a_{s}', f'tau_m_{s}'], name=f'armature_{s}'))
        mcc = mcc_block(q.current_loop, saturated=saturated[k], name=f'mcc_{s}')
        blocks.append(ct.ss(mcc.A, mcc.B, mcc.C, mcc.D, states=['v5', 'v6'], inputs=[f'V_cmd_{s}', f'I_a_{s}'],
                            outputs=[f'E_a_{s}', f'dv5_free_{s}'], name=f'mcc_{s}'))
        blocks.append(_tacho(p.motor.k_tacho, f'omega_m_{s}', f'V_tacho_{s}', f'tacho_{s}'))
    card = ct_card_block(p.velocity_loop, pair=True, clamped=False)
    blocks.append(card)
    # counter-torque split: cmd_a = V_cmd + V_bias, cmd_b = V_cmd - V_bias, each clamped on its own
    D = np.zeros((4, 4))   # inputs V_cmd_free, V_bias, V_hold_a, V_hold_b
    D[0] = [0, 0, 1, 0] if clamped[0] else [1, 1, 0, 0]     # V_cmd_a
    D[1] = [0, 0, 0, 1] if clamped[1] else [1, -1, 0, 0]    # V_cmd_b
    D[2] = [1, 1, 0, 0]                                     # V_cmd_a_free
    D[3] = [1, -1, 0, 0]                                    # V_cmd_b_free
    blocks.append(ct.ss([], [], [], D, inputs=['V_cmd_free', 'V_bias', 'V_hold_a', 'V_hold_b'],
                        outputs=['V_cmd_a', 'V_cmd_b', 'V_cmd_a_free', 'V_cmd_b_free'], name='split'))
    # the total current of the two motors
    blocks.append(ct.ss([], [], [], [[1.0, 1.0]], inputs=['I_a_a', 'I_a_b'], outputs=['I_a'], name='sum'))
    outlist = ['omega_m_a', 'theta_c', 'I_a', 'V_cmd_a', 'V_cmd_a_free', 'E_a_a', 'dv5_free_a', 'V_tacho_a',
               'delta_mesh_a', 'omega_m_b', 'I_a_a', 'I_a_b', 'V_cmd_b', 'V_cmd_b_free', 'E_a_b', 'dv5_free_b',
               'V_tacho_b', 'delta_mesh_b']
    return blocks, list(PAIR_INPUTS), outlist, list(PAIR.outputs)


def analog_system(p: AxisParams, clamped: bool = False, saturated: bool = False,
                  gap: bool = False, open_tacho: bool = False, mode: int | None = None) -> ct.StateSpace:
    """Interconnected analog system of one mode; inputs and outputs of :func:`topology`.

    The booleans set every channel of their element (both motors of a pair);
    `mode` (mode bits, see :class:`Topology`) sets channels one by one. With
    `open_tacho` (equivalent only) the card's tacho input is cut from the tacho
    and becomes an extra last input ``V_tacho_fb`` (V): the open velocity loop.
    """
    top = topology(p)
    if mode is None:
        cl = (clamped,) * len(top.clamp)
        sa = (saturated,) * len(top.sat)
        gp = (gap,) * len(top.backlash)
    else:
        cl, sa, gp = top.flags(mode)
    build = _pair if top is PAIR else _equivalent
    blocks, inputs, outlist, outputs = build(p, cl, sa, gp, open_tacho)
    return ct.interconnect(blocks, inplist=inputs, inputs=inputs, outlist=outlist, outputs=outputs,
                           check_unused=False, name='analog')


@dataclasses.dataclass
class AnalogModel:
    """All modes of the analog system, continuous and discretised at step `h`.

    Arrays are stacked by mode index: ``A[m]``, ``B[m]`` continuous; ``Phi[m]``,
    ``Gam[m]`` discrete; ``C[m]``, ``D[m]`` the outputs of the topology.
    """

    p: AxisParams
    h: float
    topology: Topology
    states: tuple[str, ...]
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    Phi: np.ndarray
    Gam: np.ndarray

    @classmethod
    def build(cls, p: AxisParams, h: float | None = None) -> 'AnalogModel':
        h = p.sim.h if h is None else h
        top = topology(p)
        gap_bits = ((1 << len(top.backlash)) - 1) << (top.n_bits - len(top.backlash))
        mats = []
        states = None
        for m in range(1 << top.n_bits):
            if p.sim.load != 'antenna' and m & gap_bits:
                mats.append(mats[m & ~gap_bits])   # no mesh without the antenna
                continue
            sys = analog_system(p, mode=m)
            states = states or tuple(sys.state_labels)
            assert tuple(sys.state_labels) == states
            Phi, Gam = discretize(sys.A, sys.B, h)
            mats.append((sys.A, sys.B, sys.C, sys.D, Phi, Gam))
        A, B, C, D, Phi, Gam = (np.ascontiguousarray(np.stack(z)) for z in zip(*mats))
        return cls(p, h, top, states, A, B, C, D, Phi, Gam)

    @property
    def inputs(self) -> tuple[str, ...]:
        return self.topology.inputs

    @property
    def outputs(self) -> tuple[str, ...]:
        return self.topology.outputs

    def state_index(self, name: str) -> int:
        """Index of a state by its label, or by its name inside its block ('theta_c', 'v5');
        for the pair, a bare name means motor A's ('omega_m' -> mechanics_omega_m_a)."""
        candidates = [name] + [f'{blk}_{name}' for blk in ('mechanics', 'armature', 'mcc', 'ct_card')]
        candidates += [f'mechanics_{name}_a', f'armature_a_{name}', f'mcc_a_{name}', f'ct_card_{name}_a']
        for c in candidates:
            if c in self.states:
                return self.states.index(c)
        raise KeyError(f'no state {name!r}; states: {", ".join(self.states)}')

    def output_index(self, name: str) -> int:
        return self.outputs.index(name)

    def input_index(self, name: str) -> int:
        return self.inputs.index(name)

    def linear(self, mode: int = 0) -> ct.StateSpace:
        return ct.ss(self.A[mode], self.B[mode], self.C[mode], self.D[mode], inputs=list(self.inputs),
                     outputs=list(self.outputs), states=list(self.states))

    def pair_bias_volts(self) -> float:
        """Counter-torque bias on each motor's command (V) for sim.bias_current (A per motor)."""
        return self.p.sim.bias_current / dc_gain(_pair_motor(self.p).current_loop)
