"""The pieces every scene model shares: the base model (strict, frozen, finite) and the
vector types."""

from __future__ import annotations

from typing import Annotated

import numpy as np
from pydantic import AfterValidator, BaseModel, ConfigDict, Field


def _non_zero(v: tuple[float, float, float]) -> tuple[float, float, float]:
    if not float(np.linalg.norm(v)) > 1e-12:
        raise ValueError("must not be the zero vector (it is a direction)")
    return v


#: A point (finite: the models refuse NaN and inf everywhere).
Vec3 = tuple[float, float, float]
#: A direction: finite and not zero.
Dir3 = Annotated[tuple[float, float, float], AfterValidator(_non_zero)]
PositiveFloat = Annotated[float, Field(gt=0)]


class _Model(BaseModel):
    # NaN and inf are refused in every float; TOML files are validated strictly (no
    # bool → float or "0.41" → 0.41 coercion) by twin.scene.io.scene_from_dict.
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)
