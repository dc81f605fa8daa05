"""A two-span continuous beam's modes computed by OpenSees, written as UFF: the stored
modal file `tests/data/two_span_beam_modes.uff` that `[structure] kind = "modal"` reads
(tests/test_modal_structure.py).

The beam: steel bar 44 mm wide × 20 mm deep, two equal spans of 2 m along z from
(0, 0.3, 7.1) (the cc truss's place in front of its camera), pinned at z = 7.1, 9.1 and
11.1 m (vertical and lateral translations held, torsion held at every support, axial at
the first), 40 elastic beam-column elements of 0.1 m, lumped translational masses ρA·dx.
OpenSees's eigenvectors are mass-normalised (checked here against the lumped masses). The
first vertical modes against the closed form of two equal pinned spans, f = λ²/(2πL²) ·
√(EI/m) with λ = π, 3.9266, 2π (antisymmetric, symmetric, antisymmetric).

Usage: ``python experiments/opensees_two_span.py [--out FILE]`` in an environment with
openseespy (``pip install openseespy``; its Linux build needs the system's libblas3 and
liblapack3) and pyuff. Independent of twin: it imports neither twin nor its FE code.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

E_PA, RHO = 210e9, 7850.0
WIDTH_M, DEPTH_M = 0.044, 0.02
SPAN_M, ELEMENTS, ORIGIN = 2.0, 40, (0.0, 0.3, 7.1)
MODES = 10


def build_and_solve():
    import openseespy.opensees as ops

    area = WIDTH_M * DEPTH_M
    i_vertical = WIDTH_M * DEPTH_M**3 / 12  # bending in the y–z plane (about x)
    i_lateral = DEPTH_M * WIDTH_M**3 / 12  # bending in the x–z plane (about y)
    j = 0.24 * WIDTH_M * DEPTH_M**3  # St Venant, b/h = 2.2
    g = E_PA / (2 * 1.3)
    ops.wipe()
    ops.model("basic", "-ndm", 3, "-ndf", 6)
    dx = 2 * SPAN_M / ELEMENTS
    mass = RHO * area * dx
    for k in range(ELEMENTS + 1):
        ops.node(k + 1, ORIGIN[0], ORIGIN[1], ORIGIN[2] + k * dx)
        m = mass / 2 if k in (0, ELEMENTS) else mass
        ops.mass(k + 1, m, m, m, 0.0, 0.0, 0.0)
    supports = {1: (1, 1, 1, 0, 0, 1), ELEMENTS // 2 + 1: (1, 1, 0, 0, 0, 1),
                ELEMENTS + 1: (1, 1, 0, 0, 0, 1)}  # fmt: skip
    for node, fix in supports.items():
        ops.fix(node, *fix)
    ops.geomTransf("Linear", 1, 1.0, 0.0, 0.0)  # local z along world x
    for k in range(ELEMENTS):
        # local y = world y (vertical): Iz (about local z = world x) is the vertical bending
        ops.element("elasticBeamColumn", k + 1, k + 1, k + 2, area, E_PA, g, j, i_lateral,
                    i_vertical, 1)  # fmt: skip
    omega2 = np.array(ops.eigen("-fullGenLapack", MODES))
    freqs = np.sqrt(omega2) / (2 * np.pi)
    nodes = np.array([ops.nodeCoord(k + 1) for k in range(ELEMENTS + 1)])
    shapes = np.array(
        [[ops.nodeEigenvector(k + 1, n + 1)[:3] for k in range(ELEMENTS + 1)] for n in range(MODES)]
    )  # (modes, nodes, 3)
    masses = np.array([mass / 2 if k in (0, ELEMENTS) else mass for k in range(ELEMENTS + 1)])
    generalised = np.einsum("nkd,k,nkd->n", shapes, masses, shapes)
    return freqs, nodes, shapes, generalised, i_vertical, area


def write(path: Path, freqs, nodes, shapes) -> None:
    import pyuff

    path.unlink(missing_ok=True)
    uff = pyuff.UFF(str(path))
    sets = [
        pyuff.prepare_164(
            units_code=1,
            units_description="SI: m, N, s",
            temp_mode=2,
            length=1.0,
            force=1.0,
            temp=1.0,
            temp_offset=273.15,
        ),
        pyuff.prepare_2411(
            node_nums=np.arange(1, len(nodes) + 1),
            def_cs=np.zeros(len(nodes), int),
            disp_cs=np.zeros(len(nodes), int),
            color=np.ones(len(nodes), int),
            x=nodes[:, 0].astype(float),
            y=nodes[:, 1].astype(float),
            z=nodes[:, 2].astype(float),
        ),
    ]
    for n, (f, phi) in enumerate(zip(freqs, shapes, strict=True), 1):
        sets.append(
            pyuff.prepare_55(
                id1="OpenSees two-span continuous beam",
                id2=f"mode {n}",
                id3="NONE",
                id4="NONE",
                id5="NONE",
                model_type=1,
                analysis_type=2,
                data_ch=2,
                spec_data_type=8,
                data_type=2,
                n_data_per_node=3,
                r1=phi[:, 0],
                r2=phi[:, 1],
                r3=phi[:, 2],
                node_nums=np.arange(1, len(nodes) + 1),
                load_case=1,
                mode_n=n,
                modal_m=1.0,
                freq=float(f),
                modal_damp_vis=0.0,
                modal_damp_his=0.0,
            )
        )
    uff.write_sets(sets, mode="add")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("tests/data/two_span_beam_modes.uff"))
    args = parser.parse_args()
    freqs, nodes, shapes, generalised, i_vertical, area = build_and_solve()
    print("generalised masses (1 = mass-normalised):", np.round(generalised, 6))
    root = np.sqrt(E_PA * i_vertical / (RHO * area))
    closed = [lam**2 / (2 * np.pi * SPAN_M**2) * root for lam in (np.pi, 3.9266, 2 * np.pi)]
    vertical = [f for f, phi in zip(freqs, shapes, strict=True)
                if np.abs(phi[:, 1]).max() > np.abs(phi[:, 0]).max()][:3]  # fmt: skip
    for f, c in zip(vertical, closed, strict=True):
        print(f"vertical mode: OpenSees {f:.4f} Hz, closed form {c:.4f} Hz ({f / c - 1:+.3%})")
    print("all modes (Hz):", np.round(freqs, 4))
    write(args.out, freqs, nodes, shapes)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
