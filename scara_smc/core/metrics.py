"""Figures of merit of a run: tracking error, peak effort and chattering.

Chattering shows as high-frequency ringing of the control signal. Two measures:

* total variation per second, ``sum_k |tau(k+1) - tau(k)| / duration`` (N m/s): a smooth
  signal varies only as much as the motion demands; a switching law adds a full swing at
  every sign change.
* high-frequency share: the fraction of the torque's signal power above a cut-off frequency
  (50 Hz by default, far above the 1 - cos reference whose content is below ~5 Hz). The
  signal's straight-line trend is removed and a Hann window applied before the FFT so the
  ends of the record do not leak power into high frequencies.

The raw peak and variation are dominated by the encoder's quantisation ringing (one count
is 41 urad; differenced over 1 ms it is a 0.04 rad/s velocity step). Beside them: the 99th
percentile of |tau| and the total variation after a moving average over a few periods
(DEFAULT_SMOOTHING_WINDOW), which a switching law still shows and ringing mostly does not.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

# Hz: the 1 - cos references carry almost nothing above a few Hz; ringing lives above this.
DEFAULT_HIGH_FREQUENCY_CUTOFF = 50.0
# s: moving average of the torque before its smoothed total variation (5 periods of 1 ms)
DEFAULT_SMOOTHING_WINDOW = 0.005
# percentile of |tau| reported beside its peak
TORQUE_PERCENTILE = 99.0


@dataclass(frozen=True)
class TrackingMetrics:
    """RMS and maximum of the Cartesian error norm |e| (m), and per axis maxima (m)."""

    rms: float
    max: float
    max_x: float
    max_y: float


def tracking_metrics(error: np.ndarray) -> TrackingMetrics:
    """Metrics of an (n, 2) array of Cartesian errors, m (NaN for none: a window of the run
    in which no sample was answered)."""
    if len(error) == 0:
        return TrackingMetrics(math.nan, math.nan, math.nan, math.nan)
    norm = np.hypot(error[:, 0], error[:, 1])
    return TrackingMetrics(float(np.sqrt(np.mean(norm ** 2))), float(norm.max()),
                           float(np.abs(error[:, 0]).max()), float(np.abs(error[:, 1]).max()))


def total_variation_rate(signal: np.ndarray, duration: float) -> np.ndarray:
    """sum |signal(k+1) - signal(k)| / duration, per column (units of signal per second)."""
    return np.abs(np.diff(signal, axis=0)).sum(axis=0) / duration


def smoothed_variation_rate(signal: np.ndarray, period: float, duration: float,
                            window: float = DEFAULT_SMOOTHING_WINDOW) -> np.ndarray:
    """total_variation_rate of ``signal`` after a moving average over ``window`` s (at least
    one sample), per column."""
    width = max(1, round(window / period))
    kernel = np.ones(width) / width
    smoothed = np.stack([np.convolve(column, kernel, mode='valid')
                         for column in np.atleast_2d(signal.T)], axis=1)
    return total_variation_rate(smoothed, duration)


def high_frequency_share(signal: np.ndarray, period: float, cutoff: float) -> np.ndarray:
    """Fraction of the detrended, Hann-windowed signal power above ``cutoff`` Hz, per column."""
    n = signal.shape[0]
    k = np.arange(n)
    shares = []
    for column in np.atleast_2d(signal.T):
        slope, offset = np.polyfit(k, column, 1)
        spectrum = np.abs(np.fft.rfft((column - slope * k - offset) * np.hanning(n))) ** 2
        freqs = np.fft.rfftfreq(n, period)
        total = spectrum[1:].sum()
        shares.append(float(spectrum[freqs > cutoff].sum() / total) if total > 0 else 0.0)
    return np.array(shares)


@dataclass(frozen=True)
class RunMetrics:
    """Metrics of one experiment (see the module docstring for chattering)."""

    tracking: TrackingMetrics
    tracking_cruise: TrackingMetrics
    peak_force: tuple[float, float]
    peak_torque: tuple[float, float]
    torque_variation_rate: tuple[float, float]
    torque_high_frequency_share: tuple[float, float]
    high_frequency_cutoff: float
    torque_percentile: tuple[float, float]
    torque_smoothed_variation_rate: tuple[float, float]
    saturation_share: float | None = None

    def as_dict(self) -> dict:
        """Plain dict for JSON, with units in the key names."""
        return {
            'tracking_error_m': asdict(self.tracking),
            'tracking_error_cruise_m': asdict(self.tracking_cruise),
            'peak_abs_force_N': list(self.peak_force),
            'peak_abs_torque_Nm': list(self.peak_torque),
            'torque_total_variation_Nm_per_s': list(self.torque_variation_rate),
            'torque_power_share_above_cutoff': list(self.torque_high_frequency_share),
            'high_frequency_cutoff_Hz': self.high_frequency_cutoff,
            'torque_saturation_share': self.saturation_share,
            f'p{TORQUE_PERCENTILE:g}_abs_torque_Nm': list(self.torque_percentile),
            'torque_smoothed_variation_Nm_per_s': list(self.torque_smoothed_variation_rate),
        }


def saturation_share(torque: np.ndarray, limits) -> float:
    """Share of samples in which some commanded torque reaches its amplifier limit."""
    return float(np.mean(np.any(np.abs(torque) >= np.asarray(limits), axis=1)))


def run_metrics(t: np.ndarray, error: np.ndarray, force: np.ndarray, torque: np.ndarray,
                cruise: tuple[float, float], cutoff: float,
                torque_limits=None) -> RunMetrics:
    """Metrics of a run sampled at times t (s), with the cruise segment [t1, t2] (s);
    with ``torque_limits`` (N m) also the share of samples at saturation."""
    period = float(t[1] - t[0])
    duration = float(t[-1] - t[0])
    in_cruise = (t >= cruise[0]) & (t <= cruise[1])
    return RunMetrics(
        tracking=tracking_metrics(error), tracking_cruise=tracking_metrics(error[in_cruise]),
        peak_force=tuple(np.abs(force).max(axis=0).tolist()),
        peak_torque=tuple(np.abs(torque).max(axis=0).tolist()),
        torque_variation_rate=tuple(total_variation_rate(torque, duration).tolist()),
        torque_high_frequency_share=tuple(high_frequency_share(torque, period, cutoff).tolist()),
        high_frequency_cutoff=cutoff,
        torque_percentile=tuple(
            np.percentile(np.abs(torque), TORQUE_PERCENTILE, axis=0).tolist()),
        torque_smoothed_variation_rate=tuple(
            smoothed_variation_rate(torque, period, duration).tolist()),
        saturation_share=None if torque_limits is None else saturation_share(torque,
                                                                             torque_limits))
