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
