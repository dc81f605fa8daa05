"""twin: a digital twin for vision-based distributed displacement measurement of bridges.

The package is organised as a one-directional data flow (see ``DESIGN.md``):
``twin.scene`` → ``twin.optics`` → (later) render, tracking, analysis, validation.
Importing :mod:`twin` has no side effects; Dr.Jit/Mitsuba are configured only when
:func:`twin.backend.load_mitsuba` is called.
"""

__version__ = "0.1.0"
