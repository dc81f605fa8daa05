"""The render settings every command shares: samples per pixel, seed, mode, frame range.

One model, so ``twin render``, ``twin run``, ``twin dataset`` and their Python functions
cannot drift apart in their defaults.
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from twin.errors import TwinError

#: Below this many samples per pixel the Monte Carlo noise that a marker's edge pixels keep
#: (static in the fast path's appearance) outweighs the sensor's noise at the threshold and
#: decides the binarised centroid's scatter and locking: quantised (too low) below ~32 spp,
#: up to 2x too high at 64 (multi-jittered sampling, docs/rendering.md).
ACCURATE_SPP = 256
#: More samples than this buy nothing measurable (the 256-spp scatter equals the 128-spp
#: one, docs/rendering.md) and would run for hours.
MAX_SPP = 4096


class RenderParams(BaseModel):
    """How frames are rendered.

    Parameters
    ----------
    spp : int
        Samples per pixel of each Mitsuba render (1 … 4096; ≥ 256 for accuracy figures).
    seed : int
        Seed of the Monte Carlo sampler and the sensor noise (0 … 2³² − 1).
    mode : {"fast", "full"}
        ``fast`` renders each marker once and moves it by its exact sub-pixel motion;
        ``full`` re-renders every frame.
    frames : str, optional
        ``START:STOP`` range of frames (default: all).
    variant : {"llvm", "cuda", "auto"}
        Mitsuba's backend: the CPU (default), a CUDA GPU, or the GPU where one is present
        (:func:`twin.backend.choose_variant`).
    """

    model_config = ConfigDict(extra="forbid", frozen=True, strict=True)

    spp: int = Field(default=ACCURATE_SPP, ge=1, le=MAX_SPP)
    seed: int = Field(default=0, ge=0, le=2**32 - 1)
    mode: Literal["fast", "full"] = "fast"
    frames: str | None = None
    variant: Literal["llvm", "cuda", "auto"] = "llvm"

    @classmethod
    def from_options(cls, **options: object) -> RenderParams:
        """Build from command-line options; a bad value raises a one-line TwinError
        naming the option (``--spp: …``)."""
        try:
            return cls(**options)
        except ValidationError as exc:
            err = exc.errors(include_url=False)[0]
            name = str(err["loc"][0]) if err["loc"] else "options"
            raise TwinError(f"--{name}: {err['msg']} (got {err.get('input')!r})") from None
