"""A fleet of antennas: N drawn from stated parameter spreads, or one params file per antenna.

GMRT has 30 antennas of one design whose sine-sweep responses differ (seed section
2.4): the counterweights differ, the anti-resonance moves with J_uc and K_ad, motor
resistance varies largely from motor to motor, the torque constant drifts with servicing.
The seed gives no numbers for the spreads; the ones below are stated with what they rest
on, and chosen so that the drawn anti-resonance spans the seed's measured ~1.0 Hz (C00)
to ~1.4 Hz at +-2 sd around the model's 1.20 Hz. Each is a normal deviation relative to
the nominal value (log-normal for friction), cut at +-2.5 sd.

Drawn antennas are named A01..AN (they are draws, not the real C00..W06); a folder of
params files gives one antenna per file, named by the file's stem, so the fleet can be the
real one once each antenna is identified (e.g. by `gmrt doctor`).
"""
from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np

from gmrt_common.axis_params import AxisParams
from gmrt_common.errors import InputError
from gmrt_common.params import load_params, replace

__all__ = ['Spread', 'SPREADS', 'FLEET_KEYS', 'Antenna', 'draw_fleet', 'folder_fleet', 'antenna_values',
           'anti_resonance_hz', 'FleetError']


class FleetError(InputError):
    """A fleet that cannot be built (bad folder, bad file); the message names it."""


@dataclasses.dataclass(frozen=True)
class Spread:
    """Relative spread of one parameter between antennas."""

    key: str            # dotted parameter name
    sd: float           # relative standard deviation (1)
    source: str
    lognormal: bool = False
    also: tuple[str, ...] = ()    # parameters scaled by the same factor


SPREADS: tuple[Spread, ...] = (
    Spread('mechanics.J_uc', 0.15, 'seed 2.4: the counterweight mass varies from antenna to antenna and the '
           'anti-resonance is sensitive to J_uc; the seed itself uses 10.9e6 (Table 2.4) and 8.9e6 (LQTR programs)'),
    Spread('mechanics.K_ad', 0.20, 'seed 2.4: the anti-resonance is sensitive to the axis compliance K_ad; '
           'measured ~1.0 Hz on C00 against the model 1.20 Hz (sec 2.3.2)'),
    Spread('mechanics.K_gp', 0.10, 'assumption: slew-ring / pinion mesh stiffness (wear, preload); the seed '
           'has one design value (TCE)'),
    Spread('effects.coulomb_friction.T_c', 0.30, 'seed 2.2 / 2.4: one motor measured in the lab; the antennas\' '
           'motors are very old and regularly serviced', lognormal=True, also=('effects.coulomb_friction.T_s',)),
    Spread('motor.R_m', 0.15, 'seed 2.4: the estimated resistance "varies largely from motor to motor" and '
           'differs from the specification sheet'),
    Spread('motor.K_t', 0.05, 'seed 2.4: the torque constant may change with servicing (K_t 0.5 in the text, '
           '0.56 in the programs); the back-EMF constant K_b moves with it (one flux)', also=('motor.K_b',)),
)

#: every parameter a fleet member sets (the spreads' keys and their companions)
FLEET_KEYS: tuple[str, ...] = tuple(k for s in SPREADS for k in (s.key,) + s.also)
_CUT = 2.5


@dataclasses.dataclass(frozen=True)
class Antenna:
    """One antenna: its name, the params file it starts from, and the values it sets (FLEET_KEYS)."""

    name: str
    config: str
    values: tuple[tuple[str, float], ...]

    def params(self) -> AxisParams:
        return replace(load_params(self.config), dict(self.values), source=f'antenna {self.name}')


def _get(p: AxisParams, key: str) -> float:
    obj = p
    for part in key.split('.'):
        obj = getattr(obj, part)
    return float(obj)


def antenna_values(p: AxisParams) -> tuple[tuple[str, float], ...]:
    """The FLEET_KEYS values of a parameter set."""
    return tuple((k, _get(p, k)) for k in FLEET_KEYS)


def draw_fleet(config: str, n: int, seed: np.random.SeedSequence) -> list[Antenna]:
    """N antennas drawn around the params file `config` (truncated normal / log-normal spreads)."""
    base = load_params(config)
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        vals: dict[str, float] = {}
        for s in SPREADS:
            z = rng.standard_normal()
            while abs(z) > _CUT:
                z = rng.standard_normal()
            factor = math.exp(s.sd * z) if s.lognormal else 1.0 + s.sd * z
            for k in (s.key,) + s.also:
                vals[k] = _get(base, k) * factor
        if vals['effects.coulomb_friction.T_s'] < vals['effects.coulomb_friction.T_c']:
            vals['effects.coulomb_friction.T_s'] = vals['effects.coulomb_friction.T_c']
        out.append(Antenna(f'A{i + 1:02d}', str(config), tuple((k, vals[k]) for k in FLEET_KEYS)))
    return out


def folder_fleet(folder: str | Path) -> list[Antenna]:
    """One antenna per params file (*.yaml) in `folder`, named by the file stem, validated now."""
    folder = Path(folder)
    if not folder.is_dir():
        raise FleetError(f'{folder}: not a folder of params files (give --antennas N or a folder of *.yaml)')
    files = sorted(folder.glob('*.yaml')) + sorted(folder.glob('*.yml'))
    if not files:
        raise FleetError(f'{folder}: no params files (*.yaml) in it; put one per antenna there '
                         f'(e.g. copies of config/azimuth.yaml with each antenna\'s values)')
    out = []
    for f in files:
        try:
            p = load_params(f)
        except Exception as exc:      # noqa: BLE001 - the loader's message names the key
            msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise FleetError(f'{f}: {msg}') from None
        out.append(Antenna(f.stem, str(f.resolve()), antenna_values(p)))
    names = [a.name for a in out]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise FleetError(f'{folder}: two files give antenna {dup[0]!r} (.yaml and .yml); keep one')
    return out


def anti_resonance_hz(p: AxisParams) -> float:
    """Lowest anti-resonance (Hz) of the mechanics: the load's lowest mode with the motor shaft held
    (the zero of the motor-torque -> motor-speed response that a sine sweep shows, seed 2.3.2)."""
    from gmrt_plant.mechanics import mechanics_matrices
    A, _ = mechanics_matrices(p.mechanics, p.motor)
    ev = np.linalg.eigvals(A[2:, 2:])
    f = np.abs(ev.imag) / (2 * np.pi)
    f = f[f > 1e-3]
    return float(f.min()) if f.size else float('nan')
