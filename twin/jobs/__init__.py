"""Jobs that write run folders: the main job and the folders of ``twin render``/``track``.

``main`` (structure → render → track → score → analyse → report), ``render`` (frames,
ground truth, ``render.json``) and ``track`` (tracks tables, scores of a rendered run).
"""
