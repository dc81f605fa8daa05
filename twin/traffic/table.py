"""Counted vehicles as a table (CSV or Parquet) and back."""

from __future__ import annotations

import os
from pathlib import Path

from twin.fileio import atomic_write, write_csv_rows
from twin.traffic.counting import CountedVehicle

COLUMNS = (
    "id",
    "direction",
    "going",
    "time_s",
    "first_line_s",
    "speed_km_h",
    "length_m",
    "width_px",
)


def count_rows(vehicles: list[CountedVehicle]) -> list[dict]:
    """One dict per vehicle, in crossing order; speed converted to km/h at this edge."""
    return [
        {
            "id": v.id,
            "direction": v.direction,
            "going": v.going,
            "time_s": round(v.time_s, 4),
            "first_line_s": round(v.first_line_s, 4),
            "speed_km_h": round(v.speed_m_s * 3.6, 3),
            "length_m": round(v.length_m, 3),
            "width_px": v.width_px,
        }
        for v in sorted(vehicles, key=lambda v: v.time_s)
    ]


def write_counts(path: str | os.PathLike[str], vehicles: list[CountedVehicle]) -> Path:
    """Write the table atomically: Parquet when ``path`` ends in ``.parquet``, else CSV."""
    rows = count_rows(vehicles)
    p = Path(path)
    if p.suffix.lower() == ".parquet":
        import pyarrow as pa
        import pyarrow.parquet as pq

        table = pa.table({c: [r[c] for r in rows] for c in COLUMNS})
        return atomic_write(p, lambda tmp: pq.write_table(table, tmp))
    return write_csv_rows(p, rows, list(COLUMNS))
