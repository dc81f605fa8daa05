"""Labelled datasets on disk: generation (resumable), verification and reading.

``twin.dataset.open(DIR)`` returns a :class:`~twin.dataset.reader.Dataset` whose
``frames`` load lazily and whose ``truth`` is an :class:`xarray.Dataset`.
"""

from twin.dataset.manifest import verify
from twin.dataset.reader import Dataset, Frames, open_dataset

open = open_dataset

__all__ = ["Dataset", "Frames", "open", "open_dataset", "verify"]
