# %% [markdown]
# # Optics quick start
#
# Load a thesis scene, look at its optics layout, and see how the depth of field and the
# marker images change with the permissible blur. This is a jupytext percent-format
# notebook: open it in Jupyter with jupytext, or run it as a script. A test executes it.

# %%
import os
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from twin.optics import apparent_diameter, blur_diameter, depth_of_field
from twin.optics.layout import scene_layout
from twin.scene import load_scene

scene = load_scene("dual_side_truss")
layout = scene_layout(scene)
print(scene.name, "—", len(layout.markers), "markers")
print(
    f"depth of field at {layout.permissible_blur_px:g} px: {layout.near_m:.2f}–{layout.far_m:.2f} m"
)

# %% [markdown]
# ## Every marker: optical path, blur and scaling factor

# %%
for m in layout.markers:
    print(
        f"{m.id:2d} {m.side:5s} {m.optical_path_m:6.3f} m  blur {m.blur_px:5.1f} px  "
        f"φ {m.apparent_diameter_px:5.1f} px  SF_v {m.sf_vertical_mm_per_px:.4f} mm/px"
    )
assert all(m.in_depth_of_field for m in layout.markers)

# %% [markdown]
# ## The camera's view: marker images in the 752 × 2048 ROI

# %%
u0, v0, w, h = scene.sensor.roi_box
fig, ax = plt.subplots(figsize=(3, 7))
for m in layout.markers:
    ax.add_patch(
        plt.Circle(
            (m.u_px - u0, m.v_px - v0),
            m.apparent_diameter_px / 2,
            color="C0" if m.side == "right" else "C1",
            alpha=0.6,
        )
    )
    ax.text(m.u_px - u0, m.v_px - v0, str(m.id), ha="center", va="center", fontsize=7)
ax.set_xlim(0, w)
ax.set_ylim(h, 0)
ax.set_aspect("equal")
ax.set_title("predicted marker images")
# run as a script, the figures go to out/notebooks/optics_quickstart/ (TWIN_NOTEBOOK_OUT)
figures = Path(os.environ.get("TWIN_NOTEBOOK_OUT", "out/notebooks")) / "optics_quickstart"
figures.mkdir(parents=True, exist_ok=True)
fig.savefig(figures / "marker_images.png", dpi=100)
fig

# %% [markdown]
# ## Blur and apparent diameter along the bridge

# %%
lens, pitch = scene.lens, scene.sensor.pixel_pitch_m
d = np.linspace(7.0, 12.0, 101)
eps_px = blur_diameter(d, lens.focal_length_m, lens.f_number, lens.focus_distance_m) / pitch
phi_px = (
    apparent_diameter(d, 0.008, lens.focal_length_m, lens.f_number, lens.focus_distance_m) / pitch
)
near, far, depth = depth_of_field(
    lens.focal_length_m, lens.f_number, lens.focus_distance_m, np.array([10, 20, 40]) * pitch
)
print("depth of field for 10/20/40 px:", np.round(depth, 2), "m")
print(f"smallest image {phi_px.min():.1f} px at {d[np.argmin(phi_px)]:.2f} m")
