"""The random streams of a render, all derived from its one seed by a SeedSequence tree.

Every stochastic part of a rendered record draws from a branch of
``numpy.random.SeedSequence(seed)`` named by a spawn key, so that streams never overlap
and adding one never shifts another (NumPy's recommended way to derive independent
streams; no hand-mixed primes)::

    seed
    ├── (APPEARANCE, i)          Mitsuba's sampler for marker i rendered at rest (fast path)
    ├── (FULL_FRAME, k, j, s)    Mitsuba's sampler for frame k, marker j, sub-exposure s
    ├── (HAZE,)                  the atmosphere's realisation (turbulence modes, screens)
    ├── (VIRTUAL, i)             single-marker checks: Mitsuba's sampler at step i
    └── sensor noise of frame k: ``default_rng([seed, k])``

The sensor branch is keyed by entropy ``(seed, k)`` rather than a spawn key: it is the
stream the frames' noise has always had, kept so that a record's noise is the same bytes
as before the tree (and independent of the others: a different entropy pool).
"""

from __future__ import annotations

import numpy as np

#: Branches of the tree (the first element of each spawn key).
APPEARANCE, FULL_FRAME, HAZE, VIRTUAL = 0, 1, 2, 3


def stream(seed: int, branch: int, *keys: int) -> np.random.SeedSequence:
    """The SeedSequence of one branch (and its keys) of the tree rooted at ``seed``."""
    return np.random.SeedSequence(int(seed), spawn_key=(int(branch), *map(int, keys)))


def derived_seed(seed: int, branch: int, *keys: int) -> int:
    """An integer seed (0 ≤ s < 2³¹, what Mitsuba's sampler and aotools take) for one
    branch of the tree."""
    return int(stream(seed, branch, *keys).generate_state(1, np.uint32)[0] >> 1)


def sensor_rng(seed: int, frame: int) -> np.random.Generator:
    """The generator of frame ``frame``'s sensor noise."""
    return np.random.default_rng([int(seed), int(frame)])
