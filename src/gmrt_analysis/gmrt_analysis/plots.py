"""Plot helpers (matplotlib, Agg): Bode pairs, time series, saved as PNG atomically."""
from __future__ import annotations

import os
import tempfile
from pathlib import Path

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

__all__ = ['plt', 'bode_axes', 'bode', 'save']


def bode_axes(title: str):
    fig, (am, ap) = plt.subplots(2, 1, sharex=True, figsize=(8, 6.5))
    am.set_title(title)
    am.set_ylabel('magnitude (dB)')
    ap.set_ylabel('phase (deg)')
    ap.set_xlabel('frequency (Hz)')
    for a in (am, ap):
        a.set_xscale('log')
        a.grid(True, which='both', alpha=0.3)
    return fig, am, ap


def bode(am, ap, f: np.ndarray, H: np.ndarray, label: str, scale: float = 1.0, **kw) -> None:
    """Plot H (complex) on a magnitude/phase pair; magnitude relative to `scale`."""
    am.plot(f, 20 * np.log10(np.abs(H) / scale), label=label, **kw)
    ap.plot(f, np.degrees(np.unwrap(np.angle(H))), label=label, **kw)


def save(fig, path: str | os.PathLike) -> Path:
    """Save a figure as PNG via a temporary file renamed into place (no partial files)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f'.{path.stem}.', suffix='.png')
    os.close(fd)
    try:
        fig.tight_layout()
        fig.savefig(tmp, dpi=110)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
        plt.close(fig)
    return path
