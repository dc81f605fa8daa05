"""SSI-cov benchmark: 18 channels × 2,400 samples (10 s at 240 Hz), 40 block rows, model
orders 2 … 60, against KOMA's ``koma.oma.covssi`` on the same data in the same run.

Run: ``.venv/bin/pip install --no-deps koma-python`` (only for this benchmark), then
``.venv/bin/python benchmarks/bench_ssi.py``. Without KOMA the baseline is skipped.
Target: at least 5× faster than KOMA with the same frequencies. twin runs SSI with BLAS on
one thread (faster for these small matrices on 2 cores); KOMA is timed as it runs by
default and again with BLAS on one thread.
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
    try:
        import koma.oma as komaoma
    except ImportError:
        print(f"ssi_cov: {t_full:.3f} s (poles {t_poles:.3f} s); KOMA not installed, no baseline")
        print(f"  twin modes: {ours}")
        return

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


if __name__ == "__main__":
    main()
