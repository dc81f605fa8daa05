"""Operational modal analysis scored against modes the twin knows: a synthetic ambient
record with known frequencies, damping and shapes, and the score of an identification.

The record is not made the way SSI models it: the modal responses are integrated at four
times the sample rate (force linear between those fine steps) and decimated, so the
sampled system is not the exact discrete state-space model the identification fits; the
measurement noise is white and independent per channel.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from twin.analysis.mac import mac
from twin.structure.response import modal_response

#: The three modes of the record: frequency (Hz) and damping ratio.
KNOWN_FREQUENCIES_HZ = (9.8, 15.6, 31.0)
KNOWN_DAMPING = (0.02, 0.04, 0.015)


@dataclass(frozen=True)
class AmbientRecord:
    """A synthetic multi-channel ambient vibration record with its true modes."""

    y: np.ndarray  # (samples, channels)
    fs_hz: float
    frequencies_hz: np.ndarray
    damping: np.ndarray
    shapes: np.ndarray  # (channels, modes)


def ambient_record(
    seed: int,
    *,
    noise_ratio: float = 3.0,
    channels: int = 18,
    duration_s: float = 10.0,
    fs_hz: float = 240.0,
    oversample: int = 4,
    damping: tuple[float, float, float] = KNOWN_DAMPING,
    frequencies_hz: tuple[float, float, float] = KNOWN_FREQUENCIES_HZ,
    forcing_hz: float | None = None,
    forcing_ratio: float = 10.0,
) -> AmbientRecord:
    """Three modes driven by white noise, each with the same spread, seen by ``channels``
    sensors along a line, plus white noise ``noise_ratio`` times the record's spread.

    Parameters
    ----------
    seed : int
        Seed of the excitation and the noise.
    noise_ratio : float
        Noise standard deviation over the modal signal's.
    channels : int
        Sensors, evenly along a unit span; mode k's shape is sin(kπx + 0.3k).
    duration_s, fs_hz : float
        Record length and sample rate.
    oversample : int
        Fine steps per sample for the integration.
    damping : (3,) tuple of float
        The modes' damping ratios.
    frequencies_hz : (3,) tuple of float
        The modes' natural frequencies.
    forcing_hz : float, optional
        A harmonic force (a machine, a periodic load) at this frequency on top of the
        white noise, ``forcing_ratio`` times the white force's spread in amplitude, on each
        mode in a random proportion: the structure's steady forced response, not a mode.

    Returns
    -------
    AmbientRecord
    """
    rng = np.random.default_rng(seed)
    n = round(duration_s * fs_hz)
    f = np.array(frequencies_hz, float)
    z = np.array(damping, float)
    force = rng.standard_normal((n * oversample, len(f)))
    if forcing_hz is not None:
        t = np.arange(n * oversample) / (fs_hz * oversample)
        share = rng.standard_normal(len(f))
        force = force + forcing_ratio * np.outer(np.sin(2 * np.pi * forcing_hz * t), share)
    q, _ = modal_response(2 * np.pi * f, z, force, 1 / (fs_hz * oversample))
    q = q[::oversample]
    x = np.linspace(0.0, 1.0, channels)
    shapes = np.stack([np.sin(np.pi * k * x + 0.3 * k) for k in range(1, len(f) + 1)], axis=1)
    y = (q / q.std(axis=0)) @ shapes.T
    y = y + noise_ratio * y.std() * rng.standard_normal(y.shape)
    return AmbientRecord(y, fs_hz, f, z, shapes)


@dataclass(frozen=True)
class IdentificationScore:
    """How an identification compares with the record's true modes."""

    found: int  # true modes matched within the frequency tolerance and MAC
    spurious: int  # identified modes near no true frequency
    frequency_errors: list[float]  # relative, of the matched modes


def score_identification(
    frequencies_hz: list[float],
    shapes: list[np.ndarray],
    record: AmbientRecord,
    *,
    tolerance: float = 0.03,
    min_mac: float = 0.9,
) -> IdentificationScore:
    """Match identified modes (frequency and shape over the record's channels) to the
    true ones: found within ``tolerance`` and MAC ≥ ``min_mac``; spurious when no true
    mode lies within ``tolerance`` of it."""
    found: dict[int, float] = {}
    spurious = 0
    for f, shape in zip(frequencies_hz, shapes, strict=True):
        k = int(np.argmin(np.abs(record.frequencies_hz - f)))
        err = f / record.frequencies_hz[k] - 1
        if abs(err) > tolerance:
            spurious += 1
        elif mac(shape, record.shapes[:, k]) >= min_mac:
            found.setdefault(k, err)
    return IdentificationScore(len(found), spurious, list(found.values()))
