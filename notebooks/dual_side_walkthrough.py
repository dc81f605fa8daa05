# %% [markdown]
# # Walkthrough: the dual-side truss, from the tap to the modes
#
# The thesis's chapter 3 experiment in the twin: a hand tap on the 4 m truss, 18 corner
# cubes seen through a half mirror and a plate mirror, frames rendered with Mitsuba,
# tracked, scored against the ground truth and turned into modes. (A 3 s record at a low
# sample count keeps this quick; `twin run --out DIR` does the full 10 s.)

# %%
import json
import tempfile
from pathlib import Path

import cv2
import numpy as np

from twin.jobs.main import run_scene
from twin.render.params import RenderParams
from twin.scene import load_scene

scene = load_scene("dual_side_truss")
scene = scene.model_copy(update={"load": scene.load.model_copy(update={"duration_s": 3.0})})
out = Path(tempfile.mkdtemp(prefix="twin_walkthrough_"))
summary = run_scene(scene, out, RenderParams(spp=16), sample_every=120)
print("wrote", sorted(p.name for p in out.iterdir()))

# %% [markdown]
# ## A frame: bright defocused disks on a dark background

# %%
frame = cv2.imread(str(out / "frames" / "frame_000120.png"), cv2.IMREAD_GRAYSCALE)
print(frame.shape, frame.dtype, "peak", frame.max(), "background", np.median(frame))

# %% [markdown]
# ## How well the camera measured the truss

# %%
worst = max(summary.markers, key=lambda m: m.rmse_mm)
print(f"worst RMSE {worst.rmse_mm:.4f} mm (marker {worst.marker}, {worst.axis})")
assert worst.rmse_mm < 0.02

# %% [markdown]
# ## Modes identified from the tracked markers, beside the FE model

# %%
for m in summary.modes:
    if m.mac and m.mac > 0.9:
        print(
            f"{m.frequency_hz:.3f} Hz  ζ={m.damping_ratio:.4f}  "
            f"FE {m.fe_frequency_hz:.3f} Hz ({m.fe_kind}), MAC {m.mac:.3f}"
        )
print(json.dumps(summary.optics.depth_of_field_m))
