"""Table 3.4 through the whole twin: for 8/6/4/2 deck plates the truss is tapped (with a
lateral component), its 18 markers are rendered (fast path) and tracked, and SSI-cov on
the tracked displacements gives the first vertical and lateral frequencies — beside the FE
values and the thesis's Table 3.4. MAC against the FE shapes of the marker motion.

Usage: ``python experiments/table_3_4_closed_loop.py [--out DIR]`` → CSV + PNG (~2 min).
"""

from __future__ import annotations

import tempfile

import matplotlib.pyplot as plt
import numpy as np
from _common import output_dir, print_table, save_figure, write_csv

from twin.analysis.identify import identify_modes
from twin.analysis.mac import mac
from twin.data import table_3_4
from twin.jobs.render import render_run
from twin.jobs.track import track_run
from twin.render.params import RenderParams
from twin.scene import load_scene
from twin.structure.build import build_model, scene_modes
from twin.structure.kinematics import marker_shapes

THESIS = table_3_4()  # plates → (vertical, lateral) Hz, twin/data/table_3_4.csv


def main() -> None:
    out = output_dir(__doc__.splitlines()[0], "table_3_4_closed_loop")
    base = load_scene("dual_side_truss")
    rows = []
    for plates, (th_v, th_l) in THESIS.items():
        st = base.structure.model_copy(update={"deck_plates": plates})
        load = base.load.model_copy(
            update={"tap_direction": (0.5, -1.0, 0.0), "tap_nodes": ("upper_right_3",)}
        )
        sc = base.model_copy(update={"structure": st, "load": load})
        with tempfile.TemporaryDirectory() as tmp:
            render_run(sc, tmp, RenderParams(spp=64), workers=2)
            tracks, _, d_m, _ = track_run(tmp)
        ids = list(tracks.marker_ids)
        moving = [i for i, m in enumerate(sc.markers) if not m.fiducial]
        chans = [(sc.markers[i].id, ax) for i in moving for ax in ("lateral", "vertical")]
        data = (
            np.stack(
                [d_m[:, ids.index(sc.markers[i].id), a] for i in moving for a in range(2)], axis=1
            )
            * 1e3
        )
        # only the credible modes count (twin.analysis.credible)
        found = identify_modes(data, chans, sc.camera.frame_rate_hz, start_s=0.55).credible
        model = build_model(sc)
        basis = scene_modes(sc, model)
        fe_shapes = marker_shapes(model, basis.shapes, sc.markers)[moving][:, :2, :]
        row = {"plates": plates, "thesis_vertical_hz": th_v, "thesis_lateral_hz": th_l}
        for kind in ("vertical", "lateral"):
            k = basis.first(kind)
            f_fe = float(basis.frequencies_hz[k])
            m = min(found, key=lambda e: abs(e.frequency_hz - f_fe))
            vec = np.array(
                [
                    m.shape[str(sc.markers[i].id)][ax]
                    for i in moving
                    for ax in ("lateral", "vertical")
                ]
            )
            row[f"fe_{kind}_hz"] = round(f_fe, 3)
            row[f"camera_{kind}_hz"] = round(m.frequency_hz, 3)
            row[f"{kind}_error_percent"] = round(100 * (m.frequency_hz / f_fe - 1), 3)
            row[f"{kind}_mac"] = round(mac(vec, fe_shapes[:, :, k].ravel()), 4)
        rows.append(row)
        print(row, flush=True)
    write_csv(out / "table_3_4_closed_loop.csv", rows)
    fig, ax = plt.subplots(figsize=(6, 4))
    n = [r["plates"] for r in rows]
    for kind, c in (("vertical", "C0"), ("lateral", "C1")):
        ax.plot(
            n,
            [r[f"thesis_{kind}_hz"] for r in rows],
            "k" + ("o" if kind == "vertical" else "^"),
            label=f"thesis {kind}",
        )
        ax.plot(n, [r[f"fe_{kind}_hz"] for r in rows], "-", color=c, label=f"FE {kind}")
        ax.plot(
            n,
            [r[f"camera_{kind}_hz"] for r in rows],
            "x",
            color=c,
            ms=9,
            label=f"camera → SSI {kind}",
        )
    ax.set_xlabel("deck plates")
    ax.set_ylabel("first frequency (Hz)")
    ax.legend(fontsize=7)
    save_figure(fig, out / "table_3_4_closed_loop.png")
    print_table("Table 3.4 through render → track → SSI", rows)
    print(f"wrote {out / 'table_3_4_closed_loop.csv'} and {out / 'table_3_4_closed_loop.png'}")


if __name__ == "__main__":
    main()
