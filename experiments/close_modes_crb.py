"""Close modes on the field girder: what an output-only Cramér–Rao bound allows, and what
SSI-cov resolves from the noise-free response.

The bound: every target mode's frequency, damping and shape estimated together from a
stationary (ambient) record.

:func:`twin.plan.crb.whittle_frequency_std_hz` bounds one mode whose shape is known (the
layout's modal filter separates it from the others); an output-only identification (SSI)
knows no shape, so two modes whose spectra overlap and whose shapes at the markers look
alike cannot be told apart however long each one's own peak is. Here the noise-weighted
channels (the layout's rows, noise of unit variance per frame) have the spectral matrix

    S(f) = Σ_r g_r(f) b_r b_rᵀ + (2 / f_s) I,   g_r(f) = 1 / ((f_r² − f²)² + (2ζ_r f_r f)²),

with b_r the mode's shape scaled so that its coordinate's variance is the FE record's
(modal forces uncorrelated between modes), and the Whittle Fisher information
I_ij = T ∫ tr(S⁻¹ ∂_iS S⁻¹ ∂_jS) df over (f_r, ζ_r, b_r) of all target modes (Whittle
1953; the one-sided convention of :mod:`twin.plan.crb`). Where the planner's modal
filter separates the modes it gives the single-mode bound (measured: one mode of 6 channels
at 4 Hz, 120 s, 0.01031 Hz, Au's law 0.01030; two orthogonal shapes at 4.0 and 4.02, 4.1 or
8 Hz within 0.03 % of the single-mode bounds; the dual-side truss's six modes within
0.1 %, printed below); with parallel shapes two modes 0.1 Hz apart (0.6 half-power
bandwidths) get 6.6× the bound of one. It is lower than the single-mode bound where the
modal filter's noise is correlated between alike modes (the single-mode bound treats it
as independent): on one guardrail line 0.77 % against 1.13 % for the 16.21 Hz mode.

References
----------
.. [1] P. Whittle, "The analysis of multiple stationary time series", J. R. Stat. Soc. B
   15(1), 125–139, 1953.
.. [2] S.-K. Au, "Uncertainty law in ambient modal identification — Part II:
   Implication and field verification", Mech. Syst. Signal Process. 48, 34–48, 2014
   (close modes).

For the layouts ``twin plan --place`` chooses on ``field_girder`` (5 markers, one
guardrail) and ``field_girder_dual`` (8, both guardrails) under 120 s of ambient forcing on
the edge nodes, and on ``dual_side_truss`` (8 markers, 30 s): the planner's single-mode
bound (:func:`twin.plan.place_bounds.mode_bounds`) beside this joint one; then SSI-cov
(:func:`twin.analysis.identify.identify_modes`, block rows 40 and 80) on the FE response
at the markers without any noise, and which target modes it returns credible within 1 %.

Usage: ``python experiments/close_modes_crb.py [--out DIR]`` (~7 min beside a render) →
``close_modes_crb.csv`` (scene, mode, FE Hz, single-mode and joint bound %, SSI-cov's
nearest credible frequency at 40 and 80 block rows).
"""

from __future__ import annotations

import argparse

import numpy as np
from _common import ambient_scene, console, output_dir, print_table, write_csv

from twin.analysis.identify import identify_modes
from twin.plan.place import candidate_rows, place_markers
from twin.plan.place_bounds import mode_bounds, mode_record
from twin.scene import load_scene
from twin.structure.simulate import simulate

#: Points per half-power bandwidth near each resonance, and how many bandwidths either
#: side are resolved that finely (the rest of the band to Nyquist gets 1,000 points).
POINTS_PER_BANDWIDTH = 20
BANDWIDTHS = 30


def _grid(freqs_hz: np.ndarray, zetas: np.ndarray, nyquist_hz: float) -> np.ndarray:
    """Frequencies resolving every resonance and the band to Nyquist."""
    parts = [np.linspace(1e-9, nyquist_hz, 1000)]
    for f, z in zip(freqs_hz, zetas, strict=True):
        bw = 2 * z * f
        lo, hi = max(f - BANDWIDTHS * bw, 1e-9), min(f + BANDWIDTHS * bw, nyquist_hz)
        parts.append(np.linspace(lo, hi, 2 * BANDWIDTHS * POINTS_PER_BANDWIDTH))
    return np.unique(np.concatenate(parts))


def _terms(f: np.ndarray, fr: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, ...]:
    """g_r(f) and its derivatives in f_r and ζ_r, each (F, K)."""
    f = f[:, None]
    den = (fr**2 - f**2) ** 2 + (2 * z * fr * f) ** 2
    d_f = 2 * (fr**2 - f**2) * 2 * fr + 2 * (2 * z * fr * f) * 2 * z * f
    d_z = 2 * (2 * z * fr * f) * 2 * fr * f
    return 1 / den, -d_f / den**2, -d_z / den**2


def joint_whittle_frequency_std_hz(
    rows: np.ndarray,
    frequencies_hz: np.ndarray,
    damping: np.ndarray,
    var_q: np.ndarray,
    fs_hz: float,
    duration_s: float,
) -> np.ndarray:
    """Cramér–Rao 1σ of every mode's frequency, all modes and shapes unknown together.

    Parameters
    ----------
    rows : (R, K) ndarray
        The layout's noise-weighted shape rows (component / its noise per frame).
    frequencies_hz, damping : (K,) ndarray
        The modes' natural frequencies and damping ratios.
    var_q : (K,) ndarray
        Variance of each modal coordinate over the record.
    fs_hz, duration_s : float
        Frame rate and record length.

    Returns
    -------
    (K,) ndarray
        σ_f in Hz (inf for a mode above Nyquist, unmoved, or that the others make
        unidentifiable).
    """
    a = np.asarray(rows, float)
    fr, z = np.asarray(frequencies_hz, float), np.asarray(damping, float)
    var_q = np.asarray(var_q, float)
    n_ch, k = a.shape
    nyq = fs_hz / 2
    out = np.full(k, np.inf)
    live = (fr > 0) & (fr < nyq) & (var_q > 0) & (np.abs(a).sum(axis=0) > 0)
    if not live.any():
        return out
    a, fr, z, var_q = a[:, live], fr[live], z[live], var_q[live]
    k = len(fr)
    f = _grid(fr, z, nyq)
    g, g_f, g_z = _terms(f, fr, z)
    level = var_q / np.trapezoid(g, f, axis=0)  # ∫ level · g df = var_q
    b = a * np.sqrt(level)  # (R, K)
    s = np.einsum("fk,rk,qk->frq", g, b, b) + (2 / fs_hz) * np.eye(n_ch)
    w = np.linalg.inv(s)  # (F, R, R)
    u = np.einsum("frq,qk->fkr", w, b)  # W b_k
    m = np.einsum("rk,fsr->fks", b, u)  # m_ks = b_kᵀ W b_s
    wt = np.gradient(f) * duration_s  # quadrature weights · T
    c = np.stack([g_f, g_z], axis=1)  # (F, 2, K): the f and ζ derivatives' scalars
    # (f, ζ) × (f, ζ): c_i c_j m_rs²
    ff = np.einsum("f,fir,fjs,frs->irjs", wt, c, c, m**2, optimize=True).reshape(2 * k, 2 * k)
    # (f, ζ of r) × (shape of s, component l): c_i g_s · 2 m_rs u_r[l]
    fb = np.einsum("f,fir,fs,frs,frl->irsl", wt, c, g, 2 * m, u, optimize=True).reshape(
        2 * k, k * n_ch
    )
    # shape × shape: g_r g_s (2 u_s[k] u_r[l] + 2 m_rs W[k, l])
    gg = np.einsum("f,fr,fs->frs", wt, g, g)
    bb = 2 * np.einsum("frs,fsk,frl->rksl", gg, u, u, optimize=True)
    bb += 2 * np.einsum("frs,frs,fkl->rksl", gg, m, w, optimize=True)
    bb = bb.reshape(k * n_ch, k * n_ch)
    info = np.block([[ff, fb], [fb.T, bb]])
    # order of ff: (i, r) with i ∈ {f, ζ}: f_r is row r
    try:
        cov = np.linalg.inv(info)
    except np.linalg.LinAlgError:
        return out
    var_f = np.diag(cov)[:k]
    res = np.where(var_f > 0, np.sqrt(np.abs(var_f)), np.inf)
    out[live] = res
    return out


def _case(name: str, n: int, modes: int, duration_s: float, prefix: str | None) -> list[dict]:
    """The bounds and the noise-free SSI of one scene's chosen layout."""
    args = argparse.Namespace(
        ambient_s=duration_s, ambient_prefix=prefix, ambient_rms_n=2000.0 if prefix else None
    )
    sc = ambient_scene(load_scene(name), args)
    found = place_markers(sc, n, modes)
    own = [m for m in found.markers if not m.fiducial]
    rows, _, _, _ = candidate_rows(sc, own, modes)
    rec = mode_record(sc, modes)
    single = mode_bounds(rows, rec).frequency_std_hz
    joint = joint_whittle_frequency_std_hz(
        rows, rec.frequencies_hz, rec.damping, rec.coordinates.var(axis=0), rec.fs_hz,
        rec.duration_s,
    )  # fmt: skip
    gt, _, _ = simulate(sc.model_copy(update={"markers": found.markers}), keep_nodes=False)
    moving = [j for j, m in enumerate(found.markers) if not m.fiducial]
    disp = np.asarray(gt.marker_displacement_m)[:, moving, :2] * 1e3
    chans = [(j, a) for j in range(len(moving)) for a in ("lateral", "vertical")]
    seen = {}
    for br in (40, 80):
        ident = identify_modes(disp.reshape(len(disp), -1), chans, rec.fs_hz, block_rows=br)
        seen[br] = [m.frequency_hz for m in ident.modes if m.credible]
    out = []
    for r, f in enumerate(rec.frequencies_hz):
        row = {"scene": name, "mode_hz": round(float(f), 3),
               "single_pct": 100 * single[r] / f if single[r] else None,
               "joint_pct": 100 * float(joint[r]) / f}  # fmt: skip
        for br, freqs in seen.items():
            hit = [h for h in freqs if abs(h / f - 1) < 0.01]
            row[f"ssi_{br}_hz"] = min(hit, key=lambda h: abs(h - f)) if hit else None
        out.append(row)
    return out


def main() -> None:
    out = output_dir(__doc__.splitlines()[0], "close_modes_crb")
    rows = _case("field_girder", 5, 4, 120.0, "edge_")
    rows += _case("field_girder_dual", 8, 4, 120.0, "edge_")
    rows += _case("dual_side_truss", 8, 6, 30.0, None)
    write_csv(out / "close_modes_crb.csv", rows)
    print_table("Cramér–Rao 1σ (% of f): single-mode and joint; SSI-cov without noise", rows)
    console.print(f"wrote {out / 'close_modes_crb.csv'}")


if __name__ == "__main__":
    main()
