"""Planning a layout before fieldwork: measurability checks, the planner, its search.

``checks`` (what makes a scene unmeasurable, with the fix), ``planner`` (focus, F-number,
per-marker predictions) and ``search`` (focal lengths × camera positions, jig offsets).
"""
