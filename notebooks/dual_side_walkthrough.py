# %% [markdown]
# # Walkthrough: the dual-side truss, from the tap to the modes
#
# The thesis's chapter 3 experiment in the twin: a hand tap on the 4 m truss, 18 corner
# cubes seen through a half mirror and a plate mirror, frames rendered with Mitsuba,
# tracked, scored against the ground truth and turned into modes. (A 3 s record at a low
# sample count keeps this quick; `twin run --out DIR` does the full 10 s.)

# %%
import json
import os
from pathlib import Path

import cv2
import numpy as np

from twin.jobs.main import run_scene
from twin.render.params import RenderParams
from twin.scene import load_scene

scene = load_scene("dual_side_truss")
scene = scene.model_copy(update={"load": scene.load.model_copy(update={"duration_s": 3.0})})
# run as a script, the run folder (report.html, plots) is out/notebooks/dual_side_walkthrough/
out = Path(os.environ.get("TWIN_NOTEBOOK_OUT", "out/notebooks")) / "dual_side_walkthrough"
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
print(summary.verdict())
worst = summary.worst()
print(f"worst RMSE {worst.rmse_mm:.4f} mm (marker {worst.marker}, {worst.axis})")
assert worst.rmse_mm < 0.02

# %% [markdown]
# ## Credible modes identified from the tracked markers, beside the FE model
#
# Only the modes that pass the OMA criteria (damping, phase collinearity, stability over
# the model orders, no harmonic of a stronger mode) are listed; the rest are
# `summary.other_poles`, each with its reason.

# %%
for m in summary.modes:
    fe = f"FE {m.fe_frequency_hz:.3f} Hz ({m.fe_kind})" if m.fe_frequency_hz else "no FE match"
    mac = f", MAC {m.mac:.3f}" if m.mac is not None else ""
    print(f"{m.frequency_hz:.3f} Hz  ζ={m.damping_ratio:.4f}  {fe}{mac}")
for m in summary.other_poles:
    print(f"not credible: {m.frequency_hz:.3f} Hz — {m.reason}")
print(json.dumps(summary.optics.depth_of_field_m))
