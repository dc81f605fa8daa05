"""SSI-cov benchmark: 18 channels × 2,400 samples (10 s at 240 Hz), 40 block rows, model
orders 2 … 60, against KOMA's ``koma.oma.covssi`` on the same data in the same run.

Run: ``bin/bench ssi`` (installs the ``bench`` extra, which holds KOMA as
``koma-python``). Target: at least 5× faster than KOMA with the same frequencies. twin runs
SSI with BLAS on one thread (faster for these small matrices on 2 cores); KOMA is timed as
it runs by default and again with BLAS on one thread.

Accuracy at low signal-to-noise (the record of :mod:`twin.validate.oma`, noise 3× the
modal signal): the principal angle between twin's leading singular subspace and a full
LAPACK SVD at model order 40, against the randomised range finder (two power iterations)
twin used before; and the credible modes over ten seeds.
"""

from __future__ import annotations

import contextlib
import io

import numpy as np
from _timing import best_of

from twin.analysis.ssi import ssi_cov, ssi_poles
from twin.structure.response import modal_response

FS = 240.0


def data() -> np.ndarray:
    rng = np.random.default_rng(0)
    t = np.arange(0, 10, 1 / FS)
    q, _ = modal_response(
        2 * np.pi * np.array([9.8, 15.6, 31.0]),
        np.array([0.02, 0.04, 0.015]),
        rng.standard_normal((len(t), 3)),
        1 / FS,
    )
    y = q @ rng.standard_normal((3, 18))
    return y + 0.01 * y.std() * rng.standard_normal(y.shape)


def main() -> None:
    y = data()
    t_poles = best_of(lambda: ssi_poles(y, FS, block_rows=40, max_order=60))
    t_full = best_of(lambda: ssi_cov(y, FS, block_rows=40, max_order=60))
    modes, _ = ssi_cov(y, FS, block_rows=40, max_order=60)
    ours = [round(m.frequency_hz, 3) for m in modes]
    accuracy()
    try:
        import koma.oma as komaoma
    except ImportError:
        raise SystemExit("KOMA is missing: run bin/bench (it installs the bench extra)") from None

    def run_koma():
        with contextlib.redirect_stdout(io.StringIO()):
            return komaoma.covssi(y, FS, 40, list(range(2, 61, 2)), showinfo=False)

    t_koma = best_of(run_koma)
    from twin.analysis.ssi import single_threaded_blas

    with single_threaded_blas():
        t_koma1 = best_of(run_koma)
    lam, _, _ = run_koma()
    f_koma = np.abs(np.concatenate([np.atleast_1d(x) for x in lam])) / (2 * np.pi)
    near = [round(float(f_koma[np.argmin(np.abs(f_koma - f))]), 3) for f in ours]
    print(
        f"ssi_poles: {t_poles:.3f} s (baseline: {t_koma:.3f}, ratio: {t_koma / t_poles:.1f}x; "
        "baseline = koma.oma.covssi, same orders)"
    )
    print(
        f"ssi_cov_with_stabilisation: {t_full:.3f} s (baseline: {t_koma:.3f}, ratio: "
        f"{t_koma / t_full:.1f}x; target 5x)"
    )
    print(
        f"ssi_cov_vs_koma_single_threaded_blas: {t_full:.3f} s (baseline: {t_koma1:.3f}, "
        f"ratio: {t_koma1 / t_full:.1f}x; KOMA with BLAS on one thread, as twin runs it)"
    )
    print(f"  twin modes {ours}; nearest KOMA poles {near}")


def randomised_range_finder(t: np.ndarray, k: int, oversample: int = 20, power: int = 2):
    """The baseline: Halko et al.'s randomised SVD with two power iterations."""
    rng = np.random.default_rng(12345)
    q = t @ rng.standard_normal((t.shape[1], k + oversample))
    for _ in range(power):
        q, _ = np.linalg.qr(t @ np.linalg.qr(t.T @ q)[0])
    q, _ = np.linalg.qr(q)
    ub, s, _ = np.linalg.svd(q.T @ t, full_matrices=False)
    return (q @ ub)[:, :k], s[:k]


def accuracy() -> None:
    from scipy.linalg import subspace_angles

    from twin.analysis.identify import identify_modes
    from twin.analysis.ssi import block_toeplitz, leading_singular
    from twin.validate.oma import ambient_record, score_identification

    rec = ambient_record(0)
    t = block_toeplitz(rec.y / rec.y.std(axis=0), 40)
    u = np.linalg.svd(t)[0][:, :40]
    ours = np.degrees(subspace_angles(u, leading_singular(t, 60)[0][:, :40]).max())
    theirs = np.degrees(subspace_angles(u, randomised_range_finder(t, 60)[0][:, :40]).max())
    print(
        f"subspace_angle_to_full_svd_order_40_low_snr: {ours:.4f} deg (baseline: {theirs:.1f}, "
        "randomised range finder with 2 power iterations)"
    )
    found = spurious = 0
    for seed in range(10):
        rec = ambient_record(seed)
        n = rec.y.shape[1]
        ident = identify_modes(rec.y, [(i, "vertical") for i in range(n)], rec.fs_hz)
        cred = ident.credible
        shapes = [np.array([m.shape[str(i)]["vertical"] for i in range(n)]) for m in cred]
        sc = score_identification([m.frequency_hz for m in cred], shapes, rec)
        found, spurious = found + sc.found, spurious + sc.spurious
    print(
        f"credible_modes_low_snr: {found} of 30 true modes found, "
        f"{spurious / 10:.1f} spurious per run (10 seeds, noise 3x the modal signal)"
    )


if __name__ == "__main__":
    main()
