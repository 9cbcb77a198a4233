"""A case's recorded signals, the truth against the same test on the nominal axis (PNG)."""
from __future__ import annotations

import copy
import math

import numpy as np

from .cases import Case
from .effects import POSITION_TESTS

__all__ = ['case_figure']


def case_figure(case: Case, config_path: str, out_png: str, zoom: tuple[float, float] | None = None) -> str:
    """Plot what the DAQ recorded for `case` (truth) over the same case without its effects
    (nominal, same test and DAQ noise seed): test input or reference, tacho A, motor current,
    cmd A, and the encoder."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    from .simulate import run_case
    truth, rec, _ = run_case(case, config_path)
    null = copy.deepcopy(case)
    null.effects = []
    null.category = 'none'
    _, nom, _ = run_case(null, config_path)
    position = case.test['kind'] in POSITION_TESTS
    fig, ax = plt.subplots(5, 1, figsize=(11, 12), sharex=True)
    t = rec['t']
    if position:
        ax[0].plot(rec['t_tick'], np.degrees(rec['theta_ref'] - rec['theta_ref'][0]) * 3600, 'k', lw=1,
                   label='reference')
        ax[0].set_ylabel('reference - start (arcsec)')
    else:
        ax[0].plot(t, rec['test_input'], 'k', lw=0.7, label='test input (recorded)')
        ax[0].set_ylabel('test input (V)')
    rows = [('V_tacho', 'tacho A (V)'), ('I_a', 'motor current (A)'), ('V_cmd', 'cmd A: current command (V)')]
    for k, (name, label) in enumerate(rows, start=1):
        tt = rec['t_V_cmd'] if name == 'V_cmd' else t
        get = (lambda r: r['I_a_a'] + r['I_a_b']) if name == 'I_a' else (lambda r, n=name: r[n])
        ax[k].plot(tt, get(nom), color='0.6', lw=0.9, label='nominal axis')
        ax[k].plot(tt, get(rec), color='C3', lw=0.7, label='truth (with the effect)')
        ax[k].set_ylabel(label)
    e0 = rec['encoder'][0]
    ax[4].step(rec['t_tick'], (nom['encoder'] - e0) / math.pi * 180 * 3600, where='post', color='0.6', lw=0.9,
               label='nominal axis')
    ax[4].step(rec['t_tick'], (rec['encoder'] - e0) / math.pi * 180 * 3600, where='post', color='C3', lw=0.8,
               label='truth')
    ax[4].set_ylabel('encoder - start (arcsec)')
    ax[4].set_xlabel('time (s)')
    for a in ax:
        a.grid(alpha=0.3)
        a.legend(loc='upper right', fontsize=8)
    if zoom:
        ax[-1].set_xlim(*zoom)
    eff = '; '.join(e['description'] for e in truth['effects'] + truth['out_of_library']) or 'no effect (null case)'
    d = case.daq
    fig.suptitle(f"{case.test['kind']} ({case.test['duration']:.0f} s) -- {eff}\n"
                 f"DAQ {d['rate']:.0f} Hz, {d['convention']}, cmd A every {d['vcmd_decimation']} sample(s)",
                 fontsize=10)
    fig.tight_layout()
    fig.savefig(out_png, dpi=110)
    plt.close(fig)
    return out_png
