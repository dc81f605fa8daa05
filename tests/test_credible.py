"""Credible modes: the OMA criteria against a record whose modes are known.

The record (twin.validate.oma): three modes (9.8, 15.6, 31.0 Hz), 18 channels, white
noise three times the modal signal's spread, 10 s at 240 Hz; ten seeds.
"""

from __future__ import annotations

import numpy as np
import pytest

from twin.analysis.identify import identify_modes
from twin.analysis.ssi import leading_singular, modal_phase_collinearity
from twin.validate.oma import ambient_record, score_identification

SEEDS = range(10)


def _identify(seed: int):
    rec = ambient_record(seed)
    chans = [(i, "vertical") for i in range(rec.y.shape[1])]
    found = identify_modes(rec.y, chans, rec.fs_hz)
    return rec, found


def _shape(mode, n):
    return np.array([mode.shape[str(i)]["vertical"] for i in range(n)])


@pytest.fixture(scope="module")
def low_snr_runs():
    return [_identify(seed) for seed in SEEDS]


def test_credible_modes_at_low_snr(low_snr_runs):
    found = spurious = spurious_all = 0
    for rec, ident in low_snr_runs:
        n = rec.y.shape[1]
        cred = ident.credible
        score = score_identification(
            [m.frequency_hz for m in cred], [_shape(m, n) for m in cred], rec
        )
        every = score_identification(
            [m.frequency_hz for m in ident.modes], [_shape(m, n) for m in ident.modes], rec
        )
        found += score.found
        spurious += score.spurious
        spurious_all += every.spurious
        assert all(m.reason for m in ident.modes)
    assert found >= 27  # of 30
    assert spurious / len(SEEDS) <= 1.0
    # the criteria do the work: without them there are many more spurious modes
    assert spurious_all > 3 * max(spurious, 1)


def test_found_modes_carry_uncertainty(low_snr_runs):
    _, ident = low_snr_runs[0]
    assert len(ident.credible) >= 2  # not a loop over nothing
    for m in ident.credible:
        assert m.frequency_std_hz is not None and 0 <= m.frequency_std_hz < 0.01 * m.frequency_hz
        assert 0.8 <= m.mpc <= 1.0
        assert 0 < m.damping_ratio <= 0.1


def test_exact_singular_vectors_match_a_full_svd():
    from scipy.linalg import subspace_angles

    from twin.analysis.ssi import block_toeplitz

    rec = ambient_record(0)
    t = block_toeplitz(rec.y / rec.y.std(axis=0), 40)
    u, s, _ = np.linalg.svd(t)
    uk, sk = leading_singular(t, 60)
    assert np.allclose(sk, s[:60], rtol=1e-4)
    for order in (10, 40, 60):
        assert np.degrees(subspace_angles(u[:, :order], uk[:, :order]).max()) < 0.1


def test_modal_phase_collinearity_of_known_shapes():
    real = np.array([1.0, -0.5, 0.25, 0.8])
    assert modal_phase_collinearity(real * np.exp(0.7j)) == pytest.approx((1.0, 0.0), abs=1e-9)
    # components in quadrature of equal size: no collinearity, 45° mean deviation
    quad = np.array([1.0, 1j, -1.0, -1j])
    mpc, mpd = modal_phase_collinearity(quad)
    assert mpc == pytest.approx(0.0, abs=1e-12)
    assert mpd == pytest.approx(45.0, abs=1e-9)


def test_harmonics_of_a_stronger_mode_are_artefacts():
    from twin.analysis.credible import assess_modes
    from twin.analysis.ssi import Mode

    def mode(f):
        return Mode(f, 0.01, np.ones(3), 28, 0.001 * f, 0.001, 0.99, 2.0, 30)

    modes = [mode(9.8), mode(19.62), mode(29.4), mode(47.05)]
    verdicts = assess_modes(modes, 240.0, [10.0, 1.0, 0.5, 0.3])
    assert [v.credible for v in verdicts] == [True, False, False, True]
    assert "2× the stronger 9.80 Hz" in verdicts[1].reason
    assert verdicts[2].artefact
    # a frame-rate sub-multiple (240 fps / 4 = 60 Hz)
    assert assess_modes([mode(60.2)], 240.0, [1.0])[0].artefact


def test_a_multiple_that_moves_the_image_more_than_a_harmonic_can_is_a_mode():
    """Two equal continuous spans have their third vertical mode at exactly 4× the first
    ((2π/π)²): by frequency alone it is the first's 4th harmonic. A tracking harmonic is
    at most the tracker's systematic error (≤ 0.25 px); a 0.7 px motion at 4× is a mode,
    0.05 px stays an artefact; where the pixel scale is unknown, the old rule. The band's
    peak of a 0.6 px sine beside a 5 px one at a quarter of its frequency reads 0.6 px."""
    from twin.analysis.credible import assess_modes
    from twin.analysis.harmonics import mode_peak_px
    from twin.analysis.ssi import Mode

    def mode(f):
        return Mode(f, 0.01, np.ones(3), 28, 0.001 * f, 0.001, 0.99, 2.0, 30)

    modes = [mode(11.7266), mode(46.9063)]
    kept = assess_modes(modes, 240.0, [1.0, 0.1], amplitude_px=[5.0, 0.7])
    assert [v.credible for v in kept] == [True, True]
    assert assess_modes(modes, 240.0, [1.0, 0.1], amplitude_px=[5.0, 0.05])[1].artefact
    assert assess_modes(modes, 240.0, [1.0, 0.1])[1].artefact
    t = np.arange(2400) / 240.0
    y = np.stack([5 * np.sin(2 * np.pi * 11.7266 * t) + 0.6 * np.sin(2 * np.pi * 46.9063 * t),
                  0.1 * np.sin(2 * np.pi * 46.9063 * t)], axis=1)  # fmt: skip
    peaks = mode_peak_px(y, 240.0, [11.7266, 46.9063, 119.0], np.array([1.0, 1.0]))
    assert peaks[0] == pytest.approx(5.0, rel=0.06) and peaks[1] == pytest.approx(0.6, rel=0.06)
    assert peaks[2] is None  # the band reaches Nyquist
    assert mode_peak_px(y, 240.0, [11.7266], np.array([np.nan, np.nan])) == [None]


def test_a_forcing_sinusoid_is_a_harmonic_and_a_light_mode_stays_credible():
    """The OMA pitfall: a 12.5 Hz harmonic force (10× the white force's spread) on an
    18-channel ambient record whose 15.6 Hz mode is damped 0.3 %, 10 seeds of 40 s. Its
    coordinate is a steady sinusoid (kurtosis 1.50) where the modes' are random (2.2–3.7):
    labelled "harmonic excitation" in 10 of 10 seeds — by SSI's cluster or, where SSI
    found no stable pole, the spectral peak — and never credible (before: credible in 2 of
    10 and silent in the rest), while the light mode stays credible in 10 of 10; spurious
    credible modes 2 in the 10 runs (0 without the forcing; 3 with the fixed 1 % / 5 %
    stability criteria before Au's uncertainty law set them)."""
    from twin.validate.oma import ambient_record

    labelled = light = spurious = 0
    for seed in range(10):
        rec = ambient_record(seed, noise_ratio=0.05, duration_s=40.0,
                             damping=(0.02, 0.003, 0.015), forcing_hz=12.5)  # fmt: skip
        found = identify_modes(rec.y, [(j, "vertical") for j in range(18)], 240.0)
        near = [m for m in found.modes if abs(m.frequency_hz - 12.5) < 0.15]
        assert not any(m.credible for m in near), seed
        labelled += any(m.reason.startswith("harmonic excitation") for m in near)
        light += any(m.credible and abs(m.frequency_hz / 15.6 - 1) < 0.01 for m in found.modes)
        true = rec.frequencies_hz
        spurious += sum(np.abs(m.frequency_hz / true - 1).min() > 0.03 for m in found.credible)
    assert labelled >= 9 and light >= 9 and spurious <= 3, (labelled, light, spurious)


def test_a_record_without_modes_says_why_nothing_was_found(low_snr_runs):
    """White noise in every channel: no credible mode, each cluster SSI-cov's stability
    leaves there saying why (its shape's phases scattered: MPC 0.41–0.54 at seed 0); a
    diagram with no cluster says why nothing was found (its best effort), where a record
    with modes gives no reason."""
    from twin.analysis.identify import Identification
    from twin.analysis.ssi import Pole

    y = np.random.default_rng(0).normal(size=(2400, 6))
    found = identify_modes(y, [(i, "vertical") for i in range(6)], 240.0)
    assert found.credible == []
    assert all(m.reason.startswith("complex shape: MPC") for m in found.modes), found.modes
    assert low_snr_runs[0][1].none_reason() is None
    shape = np.ones(3, complex)
    thin = [[Pole(o, 2.0 + 0.001 * o, 0.02, shape, stable=o < 5)] for o in range(1, 31)]
    assert (
        Identification([], thin)
        .none_reason()
        .startswith("SSI-cov found no mode: no frequency holds a stable pole at 5 or more")
    )
    few = [[Pole(o, 2.0 + 0.001 * o, 0.02, shape, stable=o < 3)] for o in range(1, 31)]
    assert "the most: 2 at 2 Hz, of 2 stable poles in all" in Identification([], few).none_reason()
    none = [[Pole(o, 2.0, 0.02, shape)] for o in range(1, 31)]
    assert Identification([], none).none_reason() == (
        "SSI-cov found no mode: no stable pole at any of the 30 orders"
    )
    # stable poles each alone at its own frequency (a random scene's 1 s record): a
    # reason, not a crash (was `max() arg is an empty sequence` inside twin run)
    lone = [[Pole(o, 2.0 * o, 0.02, shape, stable=o < 4)] for o in range(1, 31)]
    assert Identification([], lone).none_reason() == (
        "SSI-cov found no mode: its 3 stable poles agree at no frequency over the 30 model "
        "orders — too short or too noisy a record for this analysis"
    )


def test_short_records_keep_their_damped_modes_and_close_modes_stay_apart():
    """Issue 31's hard cases (experiments/oma_hard_cases.py), 10 seeds each, 18 channels:
    10 s of 9.8 / 15.6 / 41.8 Hz modes damped 2 / 4 / 1.5 % (1 % noise) — with the fixed
    Δζ ≤ 5 % the damped modes' poles, which wander with the record's own uncertainty
    (σ_ζ/ζ ≈ 0.9), were stable at too few orders: 23 of 30 found; with the stability from
    Au's uncertainty law 30 of 30 — and 60 s of 9.85 / 10.05 Hz close modes: 30 of 30, no
    spurious mode in either (one allowed)."""

    def score(seed, **case):
        rec = ambient_record(seed, noise_ratio=0.01, **case)
        found = identify_modes(rec.y, [(j, "vertical") for j in range(18)], rec.fs_hz)
        modes = found.credible
        s = score_identification(
            [m.frequency_hz for m in modes], [_shape(m, 18) for m in modes], rec
        )
        return s.found, s.spurious

    anchor = [score(s, frequencies_hz=(9.8, 15.6, 41.8), damping=(0.02, 0.04, 0.015),
                    duration_s=10.0) for s in range(10)]  # fmt: skip
    close = [score(s, frequencies_hz=(9.85, 10.05, 31.0), damping=(0.01, 0.01, 0.015),
                   duration_s=60.0) for s in range(10)]  # fmt: skip
    assert sum(f for f, _ in anchor) == 30 and sum(s for _, s in anchor) <= 1, anchor
    assert sum(f for f, _ in close) >= 29 and sum(s for _, s in close) <= 1, close
