# %% [markdown]
# # Planning a field layout: the 25 m girder seen from 40–64 m
#
# Before going to the bridge: which lens settings keep all the guardrail targets sharp
# enough, how fine a displacement each one resolves, and what breaks if the camera is moved.

# %%
from twin.optics.layout import scene_layout
from twin.plan.planner import capacity_note, plan
from twin.scene import load_scene

scene = load_scene("field_girder")
p = plan(scene)
print(f"focus {p.focus_distance_m:.1f} m, F/{p.f_number:g}: sharp {p.near_m:.1f}–{p.far_m:.1f} m")
print("targets that would fit along the sensor:", capacity_note(scene, p))
for r in p.markers:
    print(
        f"M{r.id}: {r.optical_path_m:5.1f} m  φ {r.apparent_diameter_px:5.1f} px  "
        f"SF {r.sf_vertical_mm_per_px:.3f} mm/px  resolution ≈ {r.resolution_mm * 1e3:.0f} µm"
    )
assert not p.problems

# %% [markdown]
# ## What if we may only accept 1 px of blur?

# %%
strict = scene.model_copy(
    update={"lens": scene.lens.model_copy(update={"permissible_blur_px": 1.0})}
)
ps = plan(strict)
print(f"F/{ps.f_number:g}", ps.problems or "still feasible")

# %% [markdown]
# ## The camera 20 m further back: the images shrink and the resolution coarsens

# %%
cam = scene.camera
back = scene.model_copy(
    update={
        "camera": cam.model_copy(
            update={"position_m": (cam.position_m[0], cam.position_m[1], cam.position_m[2] - 20.0)}
        )
    }
)
far_plan = plan(back)
print(
    f"worst resolution {max(r.resolution_mm for r in far_plan.markers) * 1e3:.0f} µm "
    f"(was {max(r.resolution_mm for r in p.markers) * 1e3:.0f} µm)"
)
print("outside the frame now:", [m.id for m in scene_layout(back).markers if not m.in_roi])
