"""The parameter groups of one antenna axis (SI units; volts where hardware speaks volts).

Symbols follow the seed report (Ranka 2009): Table 2.2 (motor), Table 2.3
(servo-loop components), Table 2.4 (mechanics), Table 2.1 (position loop).
Every field is required in a parameter file; the files under ``config/`` say
where each value comes from.
"""
from __future__ import annotations

import dataclasses

from gmrt_common.schema import param

__all__ = [
    'AxisParams', 'MotorParams', 'CurrentLoopParams', 'VelocityLoopParams', 'PositionLoopParams',
    'MechanicsParams', 'LimitsParams', 'EffectsParams', 'SimParams', 'DesignParams',
]

_POS = 0.0  # lower bound for strictly physical non-negative quantities


@dataclasses.dataclass(frozen=True)
class MotorParams:
    """Brushed DC motor, eq 2.1-2.3 (the seed's single equivalent motor)."""

    R_m: float = param('ohm', 1e-3, 100.0, 'armature resistance')
    L_a: float = param('H', 1e-6, 1.0, 'armature inductance (calibrated: the seed never gives it)')
    K_b: float = param('V/(rad/s)', 1e-4, 10.0, 'back-EMF constant')
    K_t: float = param('N m/A', 1e-3, 10.0, 'torque constant')
    J_m: float = param('kg m^2', 1e-5, 100.0, 'motor + gearbox inertia')
    B_m: float = param('N m/(rad/s)', _POS, 10.0, 'motor viscous friction')
    k_tacho: float = param('V/(rad/s)', 1e-4, 10.0, 'tachogenerator on the motor shaft')


@dataclasses.dataclass(frozen=True)
class CurrentLoopParams:
    """MCC card current PI (eq 2.4-2.6), SCR amplifier and current sensing."""

    R22: float = param('ohm', 1.0, 1e8, 'PI feedback series resistor')
    C5: float = param('F', 1e-12, 1e-3, 'PI feedback parallel capacitor (the current-loop "C5" of Table 2.3)')
    C6: float = param('F', 1e-12, 1e-3, 'PI feedback series capacitor')
    R23: float = param('ohm', 1.0, 1e8, 'reference input resistor')
    R24: float = param('ohm', 1.0, 1e8, 'current-feedback input resistor')
    k_ref: float = param('V/V', 1e-3, 10.0, 'reference scaling (POT 24: 10 V -> 4 V)')
    R_shunt: float = param('ohm', 1e-6, 10.0, 'current shunt')
    K_amp: float = param('V/V', 1e-3, 1e4, 'SCR amplifier gain (150 V / 12 V)')
    forward_gain: float = param('1', 1e-3, 1e4, 'calibrated loop-gain factor at the PI output')
    E_max: float = param('V', 1.0, 1e4, 'amplifier output voltage limit (+-)')
    amp_lag: float = param('s', 0.0, 1.0, 'first-order lag of the SCR amplifier (0: none, the seed\'s ideal gain)')


@dataclasses.dataclass(frozen=True)
class VelocityLoopParams:
    """Counter-torque card lead (eq 2.7-2.8) and lag (eq 2.9) networks, summing amp (eq 2.10-2.11)."""

    R1: float = param('ohm', 1.0, 1e8, 'tacho lead network')
    R2: float = param('ohm', 1.0, 1e8, 'tacho lead network')
    R3: float = param('ohm', 1.0, 1e8, 'tacho lead network')
    R4: float = param('ohm', 1.0, 1e8, 'tacho lead network (divider leg)')
    C4: float = param('F', 1e-12, 1e-3, 'tacho lead capacitor')
    R25: float = param('ohm', 1.0, 1e8, 'tacho A input resistor')
    R26: float = param('ohm', 1.0, 1e8, 'reference input resistor')
    R27: float = param('ohm', 1.0, 1e8, 'tacho B input resistor')
    R28: float = param('ohm', 1.0, 1e8, 'lag network series resistor')
    R66: float = param('ohm', 1.0, 1e8, 'lag network parallel resistor')
    C5: float = param('F', 1e-12, 1e-3, 'lag network capacitor')
    V_cmd_max: float = param('V', 0.1, 100.0, 'counter-torque card output (current command) op-amp limit (+-)')
    reference_pot: float = param('1', 0.0, 1.0, 'velocity scaling pot P1: share of the demand that reaches R26')
    tacho_b_connected: bool = param('', doc='tacho B feeds the card (false in the one-motor test of section 2.2)')


@dataclasses.dataclass(frozen=True)
class PositionLoopParams:
    """Servo-computer position loop: G2 (eq 2.12-2.13), bilinear at T."""

    G21: float = param('count/(deg s)', 0.0, 1e6, 'compensator gain: DAC counts per second per scaled degree (1024 x error in deg)')
    T21: float = param('s', 0.0, 1e4, 'lead time constant')
    T22: float = param('s', 0.0, 1e4, 'second lead time constant')
    T23: float = param('s', 0.0, 1e4, 'lag time constant')
    T: float = param('s', 1e-4, 10.0, 'sampling period')
    error_scale: float = param('1/deg', 1e-6, 1e9, 'pre-scaling of the position error in degrees')
    dac_range: float = param('V', 0.1, 100.0, 'DAC output range (+-)')


@dataclasses.dataclass(frozen=True)
class MechanicsParams:
    """Four-inertia lumped model (Table 2.4, eq 2.16-2.20, 3.11)."""

    J_g: float = param('kg m^2', 1e-6, 1e6, 'pinion inertia')
    J_c: float = param('kg m^2', 1.0, 1e10, 'controlled inertia (slew ring, yoke, cradle, CW, bull gear, reflector)')
    J_uc: float = param('kg m^2', 1.0, 1e10, 'uncontrolled inertia (quadripod and feed)')
    B_g: float = param('N m/(rad/s)', 0.0, 1e12, 'pinion viscous friction')
    B_c: float = param('N m/(rad/s)', 0.0, 1e12, 'controlled inertia viscous friction')
    B_uc: float = param('N m/(rad/s)', 0.0, 1e12, 'uncontrolled inertia viscous friction')
    K_mg: float = param('N m/rad', 1.0, 1e14, 'motor-to-pinion spring')
    K_gp: float = param('N m/rad', 1.0, 1e14, 'pinion-to-controlled-inertia spring (slew ring)')
    K_ad: float = param('N m/rad', 1.0, 1e14, 'controlled-to-uncontrolled spring (quadripod)')
    N: float = param('1', 1.0, 1e5, 'gearbox ratio')
    N_s: float = param('1', 1.0, 1e4, 'slew-ring (pinion to bull gear) ratio')


@dataclasses.dataclass(frozen=True)
class LimitsParams:
    """Hardware limits the plant enforces."""

    speed_max: float = param('rad/s', 1.0, 1e4, 'motor speed limit (2000 rpm)')
    travel_min: float = param('rad', -10.0, 10.0, 'final limit switch, lower (axis angle)')
    travel_max: float = param('rad', -10.0, 10.0, 'final limit switch, upper (axis angle)')

    def validate(self) -> None:
        if self.travel_min >= self.travel_max:
            raise ValueError(f"key 'limits.travel_min' ({self.travel_min}) must be below "
                             f"'limits.travel_max' ({self.travel_max})")


@dataclasses.dataclass(frozen=True)
class CoulombFriction:
    enabled: bool = param('', doc='motor Coulomb friction with stiction')
    T_c: float = param('N m', 0.0, 1e3, 'Coulomb (sliding) friction torque at the motor')
    T_s: float = param('N m', 0.0, 1e3, 'static friction (stiction) torque at the motor, >= T_c')
    w_s: float = param('rad/s', 0.0, 1e4, 'Stribeck speed at the motor: sliding friction T_c + (T_s - T_c) '
                                           'exp(-(w/w_s)^2); 0: stiction only at rest (Karnopp)')

    def validate(self) -> None:
        if self.T_s < self.T_c:
            raise ValueError(f"key 'effects.coulomb_friction.T_s' ({self.T_s}) is below T_c ({self.T_c}); "
                             f"stiction must be at least the sliding friction")


@dataclasses.dataclass(frozen=True)
class Backlash:
    enabled: bool = param('', doc='a dead band in the drive chain')
    width: float = param('rad', 0.0, 0.1, 'total dead band, referred to the bull gear (a gearbox dead band of '
                                          'w at the pinion shaft is w / N_s here)')
    at: str = param('', doc='where it sits: mesh (pinion / bull gear, stiffness K_gp) or gearbox (motor to '
                            'pinion, stiffness K_mg)', choices=('mesh', 'gearbox'))


@dataclasses.dataclass(frozen=True)
class CurrentLoopBandwidth:
    enabled: bool = param('', doc='impose a closed current-loop bandwidth (re-solves current_loop.forward_gain)')
    bandwidth_hz: float = param('Hz', 0.5, 5000.0, 'closed current-loop -3 dB bandwidth')


@dataclasses.dataclass(frozen=True)
class CurrentSaturation:
    enabled: bool = param('', doc='current limit on the current command')
    I_max: float = param('A', 0.1, 1e4, 'current limit of the equivalent motor')
    at: str = param('', doc="where the limit acts: command (the counter-torque card's output, cmd A, is clamped), "
                            "current_loop (inside the MCC card, on its current reference: cmd A is not clamped) or "
                            "armature (the amplifier's own limiter on the armature current: E_a cut back by "
                            "armature_gain per ampere above I_max)",
                    choices=('command', 'current_loop', 'armature'))
    foldback: float = param('A/(rad/s)', 0.0, 100.0, 'the limit falls by this much per rad/s of motor speed '
                                                      '(a speed foldback; 0: a constant limit)')
    floor: float = param('A', 0.0, 1e4, 'the lowest the foldback takes the limit')
    soft: bool = param('', doc='a soft limit, I_max tanh(I / I_max), instead of a hard clamp')
    soft_knee: float = param('', 0.0, 0.95, 'soft: linear up to k = soft_knee I_max, then k + (I_max - k) '
                                            'tanh((I - k) / (I_max - k)); 0: tanh from zero')
    armature_gain: float = param('V/A', 0.0, 1e4, 'at: armature: amplifier volts cut back per ampere of armature '
                                                  'current above I_max (the limiter\'s stiffness)')


@dataclasses.dataclass(frozen=True)
class SpeedSaturation:
    enabled: bool = param('', doc='velocity demand limited to the DAC / test input range')
    V_max: float = param('V', 0.1, 100.0, 'velocity demand limit (10 V = 2000 rpm)')


@dataclasses.dataclass(frozen=True)
class Quantization:
    enabled: bool = param('', doc='DAC and encoder quantization')
    dac_bits: int = param('bit', 1, 32, 'DAC resolution over +-dac_range')
    encoder_bits: int = param('bit', 1, 40, 'absolute encoder resolution per turn')


@dataclasses.dataclass(frozen=True)
class Delay:
    enabled: bool = param('', doc='transport delay')
    seconds: float = param('s', 0.0, 1.0, 'delay')
    at: str = param('', doc='where it acts: demand (the velocity demand, DAC + test input), tacho (the tacho '
                            'feedback into the counter-torque card) or current_command (card output to the MCC card)',
                    choices=('demand', 'tacho', 'current_command'))


@dataclasses.dataclass(frozen=True)
class TorqueSaturation:
    enabled: bool = param('', doc='magnetic saturation of the motor: the torque per ampere falls above I_sat')
    I_sat: float = param('A', 0.1, 1e4, 'armature current above which the torque constant falls')
    slope: float = param('', 0.0, 1.0, 'torque per ampere above I_sat, as a share of K_t (1: no saturation)')


@dataclasses.dataclass(frozen=True)
class BrushDrop:
    enabled: bool = param('', doc='voltage drop at the motor brushes: V_b min(|I| / I_knee, 1) against the current')
    V_b: float = param('V', 0.0, 100.0, 'brush contact drop at currents above I_knee (both brushes)')
    I_knee: float = param('A', 0.01, 100.0, 'armature current where the drop reaches V_b (linear below it)')


@dataclasses.dataclass(frozen=True)
class EffectsParams:
    """Effects the ideal linear model leaves out: each switchable and parameterised."""

    coulomb_friction: CoulombFriction
    backlash: Backlash
    current_loop_bandwidth: CurrentLoopBandwidth
    current_saturation: CurrentSaturation
    speed_saturation: SpeedSaturation
    quantization: Quantization
    delay: Delay
    torque_saturation: TorqueSaturation
    brush_drop: BrushDrop


@dataclasses.dataclass(frozen=True)
class SimParams:
    """Batch-simulator settings."""

    h: float = param('s', 1e-6, 0.01, 'fixed step of the continuous part (exact discretisation)')
    load: str = param('', doc='antenna: four-inertia mechanics; motor_only: the motor shaft alone (section 2.2 test)',
                      choices=('antenna', 'motor_only'))
    motors: str = param('', doc='equivalent: one motor as in the seed; pair: the two counter-torqued motors',
                        choices=('equivalent', 'pair'))
    bias_current: float = param('A', 0.0, 100.0, 'counter-torque bias current per motor (pair model only)')


@dataclasses.dataclass(frozen=True)
class DesignParams:
    """Eq 3.16 design model: the current loop replaced by a gain."""

    kf: float = param('V/A', 1e-6, 100.0, 'current loop as a gain: velocity-loop output volts per ampere')


@dataclasses.dataclass(frozen=True)
class AxisParams:
    """Every parameter of one axis."""

    axis: str = param('', doc='which axis the set describes', choices=('azimuth', 'elevation'))
    motor: MotorParams
    current_loop: CurrentLoopParams
    velocity_loop: VelocityLoopParams
    position_loop: PositionLoopParams
    mechanics: MechanicsParams
    limits: LimitsParams
    effects: EffectsParams
    design: DesignParams
    sim: SimParams
    lqg: LqgParams


@dataclasses.dataclass(frozen=True)
class LqgParams:
    """Chapter 3 optimal controllers on the eq 3.16 design model (gmrt_lqg).

    Diagonal weights are listed over the states x1..x10 of eq 3.16 (theta_m, omega_m,
    theta_g, omega_g, theta_c, omega_c, theta_uc, omega_uc, z, w) or over the three
    measurements (omega_m, theta_c, z); each in the unit squared of its signal.
    """

    lqr_Q: tuple[float, ...] = param('1/state^2', 0.0, 1e20, 'LQR state weight, diagonal of Q (eq 3.26)', length=10)
    lqr_R: float = param('1/V^2', 1e-12, 1e12, 'LQR weight on the velocity demand (eq 3.27)')
    lqr_offset: float = param('rad', -0.1, 0.1, 'initial dish offset of the LQR response (Fig 3.2-3.3)')
    tracker_Q1: tuple[float, ...] = param('1/state^2', 0.0, 1e20,
                                          'LQTR weight on the fictitious output (I - L C) x, diagonal of Q1 (eq 3.52)',
                                          length=10)
    tracker_Q2: float = param('1/rad^2', 0.0, 1e20, 'LQTR weight on the dish position error (eq 3.53)')
    tracker_R: float = param('1/V^2', 1e-12, 1e12, 'LQTR weight on the velocity demand (eq 3.54)')
    ramp_rate: float = param('rad/s', 0.0, 0.1, 'rate of the ramp reference model (eq 3.30-3.32)')
    estimator_Q: tuple[float, ...] = param('state^2/s', 0.0, 1e20,
                                           'estimator process-noise intensity, diagonal (eq 3.69)', length=10)
    estimator_R: tuple[float, ...] = param('signal^2 s', 1e-20, 1e20,
                                           'estimator measurement-noise intensity of omega_m, theta_c, z (eq 3.70)',
                                           length=3)
    estimator_model: str = param('', doc="closed_loop: Ke designed on (A + B K1)' as the third program; "
                                         "plant: the Kalman filter of the plant A", choices=('closed_loop', 'plant'))
    integral_Q: float = param('1/(rad s)^2', 0.0, 1e20, 'LQI weight on the integral of the dish position error')
    integral_action: bool = param('', doc='the discrete controller integrates the position error (LQI gains)')
    rate: float = param('Hz', 1.0, 1000.0, 'sample rate of the discrete LQG controller')
    transfer_time: float = param('s', 0.0, 100.0, 'bumpless transfer: decay time of the take-over offset')
