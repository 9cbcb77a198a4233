"""The seed's Appendix A "bode plot from detailed frequency tests" program, and what it computes.

One DAQ file per test frequency (a single sine at the velocity-loop test
input); for each file the program (lines 25-33)::

    sa1 = fft(x(:,input_col));  sa2 = fft(-x(:,output_col));
    [mag1, i1] = max(abs(sa1));  freq = (i1 - 1)/(n - 1)/dt;  phase1 = angle(sa1(i1));
    [mag2, i2] = max(abs(sa2));  phase2 = angle(sa2(i2));
    phase = (phase2 - phase1)*180/pi;  mag = 10*log(mag2/mag1);

What that is, and where it departs from a frequency-response estimate
(:func:`seed_program` reproduces it line by line, :func:`sine_response` is
the project's estimate from the same file):

1. ``10*log`` is the natural logarithm: "dB" = 10 ln(ratio) = 1.151 x 20 log10(ratio);
   the magnitudes are 15 % too large in dB (and of the right sign);
2. the output is negated (``-x``): +180 deg on every phase (the tacho's
   polarity on the card), which the plot keeps;
3. the phase difference is not wrapped: it lies anywhere in (-360, 360) deg,
   so neighbouring frequencies jump by 360 deg: the "erratic change in phase"
   of section 2.4 when one of the two angles crosses +-180 deg;
4. ``(i - 1)/(n - 1)/dt`` should be ``(i - 1)/(n dt)``: frequencies are
   n/(n-1) too high (0.01 % for 10 000 samples: harmless);
5. the input and output peaks are searched independently over the whole
   spectrum, DC and the mirrored negative frequencies included: an offset on
   the input (DC larger than the sine's bin), a 50 Hz pick-up or a harmonic
   on the output larger than the fundamental takes another bin, and the
   "gain" compares different frequencies. Even on a clean sine the search
   is a tie: a real record has ``|X(k)| = |X(n - k)|``, so the peak and its
   mirror are equal and rounding in the FFT picks one; when it picks the
   mirror for one channel only, that channel's phase is negated (and
   ``freq`` reads fs - f when it is the input): another source of the
   erratic phase;
6. rectangular window on a record that is not a whole number of periods:
   the sine leaks into neighbouring bins, the peak bin's magnitude is low by
   up to 3.9 dB (scalloping) and its phase is off by up to 90 deg times the
   fractional bin offset, but input and output leak alike, so the ratio and
   the phase difference are nearly right when both peaks sit in the same bin.

The project's estimate (:func:`sine_response`) finds the test frequency from
the input (interpolated peak of a Hann-windowed spectrum, then the frequency
within one bin that fits the input best), fits
a sin + b cos + c to both channels at that frequency by least squares over
the whole record (no leakage, DC removed, harmonics and pick-up orthogonal),
and reports 20 log10 of the gain and the wrapped phase of y/u, with the
output's polarity as recorded.
"""
from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np

__all__ = ['SeedPoint', 'seed_program', 'seed_program_files', 'sine_response', 'SineResponse']


@dataclasses.dataclass
class SeedPoint:
    freq: float          # Hz, as the program computes it
    mag: float           # "dB" as the program computes it (10 ln)
    phase: float         # deg, unwrapped difference as the program computes it
    i_in: int            # 1-based FFT bin of the input peak
    i_out: int           # 1-based FFT bin of the output peak


def seed_program(x: np.ndarray, dt: float, input_col: int, output_col: int) -> SeedPoint:
    """Lines 24-33 of the program on one data matrix `x` (rows x columns; 1-based column numbers)."""
    n = x.shape[0]
    sa1 = np.fft.fft(x[:, input_col - 1])
    sa2 = np.fft.fft(-x[:, output_col - 1])
    i1 = int(np.argmax(np.abs(sa1)))           # MATLAB's max: the first of equal maxima
    i2 = int(np.argmax(np.abs(sa2)))
    freq = i1 / (n - 1) / dt                   # (mag1_index - 1)/(n-1)/dt with a 1-based index
    phase = (np.angle(sa2[i2]) - np.angle(sa1[i1])) * 180.0 / math.pi
    mag = 10.0 * math.log(np.abs(sa2[i2]) / np.abs(sa1[i1]))
    return SeedPoint(float(freq), float(mag), float(phase), i1 + 1, i2 + 1)


def seed_program_files(folder: str | Path, dt: float, input_col: int, output_col: int, hline: int) -> list[tuple[str, SeedPoint]]:
    """The whole program: every ``*.txt`` in `folder` (importdata with `hline` header lines, tab-delimited)."""
    from .daq import read_table
    out = []
    for f in sorted(Path(folder).glob('*.txt')):
        table = read_table(f, 'tab', hline)
        out.append((f.name, seed_program(table.data, dt, input_col, output_col)))
    return out


@dataclasses.dataclass
class SineResponse:
    freq: float          # Hz
    gain_db: float       # 20 log10 |y/u|
    phase_deg: float     # wrapped to (-180, 180]
    H: complex
    residual_rms: float  # of y after the fitted sine and offset (V): noise, harmonics, pick-up


def _fit(t: np.ndarray, x: np.ndarray, f: float) -> tuple[complex, np.ndarray]:
    w = 2 * math.pi * f
    M = np.column_stack([np.sin(w * t), np.cos(w * t), np.ones_like(t)])
    c, *_ = np.linalg.lstsq(M, x, rcond=None)
    # x ~ a sin + b cos = Im((b + j a)... as a phasor: x = Re(P e^{j w t}) with P = b - j a
    return complex(c[1], -c[0]), x - M @ c


def _peak_frequency(u: np.ndarray, fs: float) -> float:
    n = u.size
    w = np.hanning(n)
    U = np.abs(np.fft.rfft((u - u.mean()) * w))
    k = int(np.argmax(U[1:])) + 1
    if 1 <= k < U.size - 1:                        # parabolic interpolation on log magnitude
        a, b, c = np.log(U[k - 1] + 1e-300), np.log(U[k] + 1e-300), np.log(U[k + 1] + 1e-300)
        d = 0.5 * (a - c) / (a - 2 * b + c) if (a - 2 * b + c) != 0 else 0.0
    else:
        d = 0.0
    return (k + d) * fs / n


def sine_response(t: np.ndarray, u: np.ndarray, y: np.ndarray, f: float | None = None) -> SineResponse:
    """Gain and phase of y over u at the test frequency (found from u when not given)."""
    fs = 1.0 / float(np.median(np.diff(t)))
    f0 = _peak_frequency(u, fs) if f is None else f
    if f is None:                                   # refine: the frequency that fits u best (within one bin)
        import scipy.optimize
        b = fs / u.size

        def sse(x):
            r = _fit(t, u, x)[1]
            return float(r @ r)
        f0 = float(scipy.optimize.minimize_scalar(sse, bounds=(f0 - b, f0 + b), method='bounded',
                                                  options={'xatol': 1e-9 * fs}).x)
    Pu, _ = _fit(t, u, f0)
    Py, ry = _fit(t, y, f0)
    H = Py / Pu
    return SineResponse(float(f0), float(20 * math.log10(abs(H))), float(math.degrees(np.angle(H))), H,
                        float(np.sqrt(np.mean(ry ** 2))))
