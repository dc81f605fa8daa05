"""Which identified modes a user can believe: the criteria of automated OMA.

A cluster of stable SSI poles is a *credible* mode when

- its damping ratio is physical for a bridge (0 < ζ ≤ ``max_damping``): noise poles and
  the tails of the spectrum come out with ζ of 0.1–0.5;
- its shape is a normal mode: modal phase collinearity MPC ≥ ``min_mpc`` (a structural
  mode with proportional damping has every component in phase or in anti-phase, noise
  poles are complex, MPC 0–0.7);
- enough model orders found it: at least ``min_order_fraction`` of the orders tried (a
  physical mode appears from some order on and stays; a noise pole comes and goes);
- its frequency is consistent across those orders (spread ≤ ``max_frequency_spread``);
- it is not a measurement artefact: an integer multiple (2×–5×) of a stronger plausible
  mode's frequency — the harmonics that pixel locking of a moving binarised edge adds to
  a large vibration — unless it moves a marker by more than any such harmonic can
  (:data:`twin.analysis.harmonics.MAX_TRACKING_HARMONIC_PX`, where the channels' pixel
  scale is known), or a sub-multiple of the frame rate;
- it is not a split of a better-supported mode within 0.5 % (the same mode's poles
  divided between two shapes).

The limits were set on a synthetic 18-channel ambient record with three known modes and
noise three times their amplitude (tests/test_credible.py, 10 seeds): there every true
mode passes (28 of 30 found within 3 % and MAC ≥ 0.9) and at most one spurious mode per
run does (0 measured).

References
----------
.. [1] E. Reynders, J. Houbrechts and G. De Roeck, "Fully automated (operational) modal
   analysis", Mech. Syst. Signal Process. 29, 228–250, 2012.
.. [2] R. S. Pappa, K. B. Elliott and A. Schenk, J. Guid. Control Dyn. 16(5), 852–858, 1993.
"""

from __future__ import annotations

from dataclasses import dataclass

from twin.analysis.harmonics import MAX_TRACKING_HARMONIC_PX
from twin.analysis.ssi import Mode


@dataclass(frozen=True)
class CredibilityLimits:
    """The thresholds of :func:`assess_modes`."""

    max_damping: float = 0.10
    min_mpc: float = 0.8
    min_order_fraction: float = 0.3
    max_frequency_spread: float = 0.01
    #: Relative tolerance of a harmonic or frame-rate coincidence.
    harmonic_tolerance: float = 0.01
    max_harmonic: int = 5
    #: Two plausible clusters closer than this (relative) are one mode split in two.
    split_tolerance: float = 0.005
    #: A harmonic must be weaker than its fundamental by this factor (spectral amplitude).
    harmonic_weaker: float = 0.7


@dataclass(frozen=True)
class Verdict:
    """Whether one mode is credible, and why (or why not)."""

    credible: bool
    reason: str
    artefact: bool = False


def _harmonic_of(
    i: int,
    modes: list[Mode],
    strength: list[float],
    bases: set[int],
    lim: CredibilityLimits,
    amplitude_px: float | None = None,
) -> Mode | None:
    """The stronger, physically plausible mode of which mode i is an integer multiple.

    A distortion product lies at k·f₀ exactly, so the test allows 0.2 % or three times
    the spread of k·f₀ (the fundamental's cluster spread times k), whichever is larger, at
    most ``harmonic_tolerance``: a physical mode 0.4 % from a multiple of a sharply
    identified mode is not taken for its harmonic (the truss's 47.66 Hz torsion mode beside
    3 × 15.94 Hz). Only modes that pass the physical criteria count as fundamentals. A
    mode whose image motion (``amplitude_px``) exceeds what the tracking's harmonics reach
    is no harmonic.
    """
    if amplitude_px is not None and amplitude_px > MAX_TRACKING_HARMONIC_PX:
        return None
    f = modes[i].frequency_hz
    for j in bases:
        base = modes[j]
        if j == i or base.frequency_hz >= f or strength[i] >= lim.harmonic_weaker * strength[j]:
            continue
        k = round(f / base.frequency_hz)
        tol = min(lim.harmonic_tolerance * f, max(3 * k * _spread(base), 0.002 * f))
        if 2 <= k <= lim.max_harmonic and abs(f - k * base.frequency_hz) <= tol:
            return base
    return None


def _split_of(i: int, modes: list[Mode], bases: set[int], lim: CredibilityLimits) -> Mode | None:
    """A better-supported plausible mode within ``split_tolerance`` of mode i: two clusters
    that close are one mode's poles split between two shapes (a weak subset of channels),
    closer than a 10 s record resolves two modes."""
    m = modes[i]
    for j in bases:
        o = modes[j]
        if (
            j != i
            and o.poles > m.poles
            and abs(m.frequency_hz / o.frequency_hz - 1) <= lim.split_tolerance
        ):
            return o
    return None


def _spread(m: Mode) -> float:
    return m.frequency_std_hz if m.frequency_std_hz == m.frequency_std_hz else 0.0


def assess_modes(
    modes: list[Mode],
    fs_hz: float,
    strength: list[float],
    limits: CredibilityLimits | None = None,
    amplitude_px: list[float | None] | None = None,
) -> list[Verdict]:
    """The credibility of each SSI mode.

    Parameters
    ----------
    modes : list of Mode
        Clusters from :func:`twin.analysis.ssi.cluster_modes`.
    fs_hz : float
        Frame (sample) rate, for frame-rate artefacts.
    strength : list of float
        A measure of each mode's size in the record (the mean amplitude spectrum of the
        channels at its frequency), to tell a harmonic from its fundamental.
    limits : CredibilityLimits, optional
        The thresholds (defaults above).
    amplitude_px : list of float or None, optional
        Each mode's largest image motion (px, :func:`twin.analysis.harmonics.mode_peak_px`;
        None where not known): a multiple of a stronger mode that moves the image more
        than the tracking's harmonics can is a mode of its own.

    Returns
    -------
    list of Verdict
        One per mode: ``credible`` and a ``reason`` in words; ``artefact`` for harmonics
        and frame-rate coincidences.
    """
    lim = limits or CredibilityLimits()
    physical = [_physical(m, lim) for m in modes]
    bases = {i for i, v in enumerate(physical) if v.credible}
    out = []
    peaks = amplitude_px or [None] * len(modes)
    for i, m in enumerate(modes):
        base = _harmonic_of(i, modes, strength, bases, lim, peaks[i])
        sub = next(
            (
                k
                for k in range(2, 5)
                if abs(m.frequency_hz / (fs_hz / k) - 1) <= lim.harmonic_tolerance
            ),
            None,
        )
        split = _split_of(i, modes, bases, lim)
        if base is not None:
            k = round(m.frequency_hz / base.frequency_hz)
            out.append(
                Verdict(
                    False,
                    f"measurement artefact: {k}× the stronger {base.frequency_hz:.2f} Hz mode "
                    "(harmonic of the tracking, e.g. pixel locking)",
                    artefact=True,
                )
            )
        elif sub is not None:
            out.append(
                Verdict(
                    False,
                    f"measurement artefact: the frame rate / {sub} ({fs_hz / sub:.2f} Hz)",
                    True,
                )
            )
        elif split is not None and physical[i].credible:
            out.append(
                Verdict(
                    False,
                    f"split of the {split.frequency_hz:.2f} Hz mode ({m.poles} poles against "
                    f"its {split.poles})",
                )
            )
        else:
            out.append(physical[i])
    return out


def _physical(m: Mode, lim: CredibilityLimits) -> Verdict:
    """The damping, phase-collinearity, order-support and scatter criteria."""
    fraction = m.poles / m.orders if m.orders else 0.0
    spread = m.frequency_std_hz / m.frequency_hz if m.frequency_hz > 0 else float("inf")
    if not 0 < m.damping_ratio <= lim.max_damping:
        return Verdict(False, f"damping ζ = {m.damping_ratio:.3f} beyond {lim.max_damping:g}")
    if not m.mpc >= lim.min_mpc:
        return Verdict(False, f"complex shape: MPC {m.mpc:.2f} below {lim.min_mpc:g}")
    if fraction < lim.min_order_fraction:
        return Verdict(
            False,
            f"found at {m.poles} of {m.orders} model orders (below {lim.min_order_fraction:.0%})",
        )
    if spread > lim.max_frequency_spread:
        return Verdict(False, f"frequency scatters by {spread:.1%} across the model orders")
    return Verdict(
        True,
        f"stable at {m.poles} of {m.orders} orders, ζ = {m.damping_ratio:.3f}, MPC {m.mpc:.2f}",
    )
