"""Published numbers from the thesis, as CSV files, for tests and experiments.

Load them with :func:`thesis_table`; each file's header comment gives its source.
"""

from __future__ import annotations

import csv
import io
from importlib import resources


def thesis_table(name: str) -> list[dict[str, str]]:
    """Rows of ``twin/data/<name>.csv`` (``#`` comment lines skipped), values as strings."""
    text = resources.files(__package__).joinpath(f"{name}.csv").read_text(encoding="utf-8")
    lines = [ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    return list(csv.DictReader(io.StringIO("\n".join(lines))))


def table_3_4() -> dict[int, tuple[float, float]]:
    """Thesis Table 3.4: deck plates → (first vertical, first lateral) frequency in Hz."""
    return {
        int(r["deck_plates"]): (float(r["vertical_hz"]), float(r["lateral_hz"]))
        for r in thesis_table("table_3_4")
    }


def fig_3_12_peaks() -> dict[str, tuple[float, float]]:
    """Thesis Fig. 3.12 (text of §3.3.2): side → (lowest, highest) marker peak in DN."""
    return {
        r["side"]: (float(r["peak_min_dn"]), float(r["peak_max_dn"]))
        for r in thesis_table("fig_3_12")
    }
