"""Work that goes on in a forked child process while this one does something else.

The main job's tail (3-D views, score plots) does not depend on the modal analysis and the
analysis does not depend on it, so on two cores they run side by side. The child is a
``fork`` of this process (it sees the same objects, nothing is pickled on the way in); its
result comes back through a pipe. Where ``fork`` is not available or there is one core,
the work runs here when its result is asked for.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import pickle
import traceback
from collections.abc import Callable
from typing import Any

from twin.errors import TwinError


def children_pay() -> bool:
    """Whether work in child processes can go faster: two or more cores, and not a
    daemonic process (a pool or Dask worker), which may not start children."""
    return (os.cpu_count() or 1) >= 2 and not mp.current_process().daemon


def _child(conn, fn: Callable[..., Any], args: tuple) -> None:  # pragma: no cover - child
    try:
        conn.send((True, fn(*args)))
    except BaseException as exc:  # everything goes back to the parent
        try:
            conn.send((False, exc))
        except (pickle.PicklingError, TypeError, AttributeError):  # it does not pickle
            conn.send((False, TwinError(traceback.format_exc(limit=3))))
    finally:
        conn.close()


class Background:
    """``fn(*args)`` in a forked child; :meth:`result` waits for it (and re-raises what it
    raised). With ``inline`` (or no ``fork``, one core, or in a daemonic process, which may
    not start children) it runs in :meth:`result`."""

    def __init__(self, fn: Callable[..., Any], *args: Any, inline: bool | None = None) -> None:
        self._fn, self._args = fn, args
        if inline is None:
            inline = not children_pay() or "fork" not in mp.get_all_start_methods()
        self._proc = None
        if not inline:
            ctx = mp.get_context("fork")
            self._recv, send = ctx.Pipe(duplex=False)
            self._proc = ctx.Process(target=_child, args=(send, fn, args), daemon=True)
            self._proc.start()
            send.close()

    def run_here(self) -> Any:
        """``fn(*args)`` in this process (e.g. again, after the child died)."""
        return self._fn(*self._args)

    def result(self) -> Any:
        """What ``fn`` returned; what it raised is raised here. A child that died without
        an answer (a crash in a native library) is a TwinError with its exit code."""
        if self._proc is None:
            return self.run_here()
        try:
            ok, value = self._recv.recv()
        except EOFError:
            self._proc.join()
            raise TwinError(
                f"a background worker ({getattr(self._fn, '__name__', 'task')}) ended "
                f"without an answer (exit code {self._proc.exitcode})"
            ) from None
        finally:
            self._recv.close()
        self._proc.join()
        if not ok:
            raise value
        return value
