"""Counting scored against the traffic generator's truth."""

from __future__ import annotations

import numpy as np

from twin.scene.models import Vehicle
from twin.traffic.counting import CountedVehicle
from twin.traffic.generator import vehicle_length_m
from twin.traffic.sideview import SideView, line_crossing_times

#: A count matches a true vehicle of its direction whose front crossed the second line
#: within this time of the counted crossing.
MATCH_S = 0.5


def true_passes(
    view: SideView, vehicles: list[Vehicle], span: tuple[float, float], duration_s: float
) -> list[dict]:
    """The vehicles that cross both detection lines within the record, with their times.

    Parameters
    ----------
    view : SideView
        The counting camera (detection lines, lanes).
    vehicles : list of Vehicle
        The generated stream.
    span : (float, float)
        The span's z range.
    duration_s : float
        Record length.

    Returns
    -------
    list of dict
        Per vehicle: direction, crossing time, true speed and length.
    """
    lane_name = {ln.direction: ln.name for ln in view.lanes}
    rows = []
    for i, v in enumerate(vehicles):
        t1, t2 = line_crossing_times(view, v, span)
        if 0 <= t1 and t2 < duration_s:
            rows.append(
                {
                    "index": i,
                    "direction": lane_name[v.direction],
                    "time_s": float(t2),
                    "first_line_s": float(t1),
                    "speed_m_s": v.speed_m_s,
                    "length_m": vehicle_length_m(v),
                    "vehicle_class": v.vehicle_class,
                }
            )
    return rows


def match_counts(counted: list[CountedVehicle], truth: list[dict]) -> list[tuple[int, int]]:
    """Pair counted vehicles with true ones: same direction, nearest in time within
    ``MATCH_S``.

    Parameters
    ----------
    counted : list of CountedVehicle
        The counter's output.
    truth : list of dict
        From :func:`true_passes`.

    Returns
    -------
    list of (int, int)
        (counted index, truth index).
    """
    pairs = sorted(
        (abs(c.time_s - t["time_s"]), ci, ti)
        for ci, c in enumerate(counted)
        for ti, t in enumerate(truth)
        if c.direction == t["direction"] and abs(c.time_s - t["time_s"]) < MATCH_S
    )
    used_c, used_t, out = set(), set(), []
    for _, ci, ti in pairs:
        if ci not in used_c and ti not in used_t:
            used_c.add(ci)
            used_t.add(ti)
            out.append((ci, ti))
    return out


def score_counts(counted: list[CountedVehicle], truth: list[dict]) -> dict:
    """The counts scored against the truth.

    Parameters
    ----------
    counted : list of CountedVehicle
        The counter's output.
    truth : list of dict
        From :func:`true_passes`.

    Returns
    -------
    dict
        Per direction: true and counted numbers, precision, recall, and the length and
        speed errors of the matched vehicles (mean and largest absolute).
    """
    pairs = match_counts(counted, truth)
    out = {}
    for d in sorted({t["direction"] for t in truth} | {c.direction for c in counted}):
        cs = [i for i, c in enumerate(counted) if c.direction == d]
        ts = [i for i, t in enumerate(truth) if t["direction"] == d]
        m = [(ci, ti) for ci, ti in pairs if counted[ci].direction == d]
        dl = np.array([counted[ci].length_m - truth[ti]["length_m"] for ci, ti in m])
        dv = np.array([counted[ci].speed_m_s - truth[ti]["speed_m_s"] for ci, ti in m])
        out[d] = {
            "true": len(ts),
            "counted": len(cs),
            "matched": len(m),
            "precision": len(m) / len(cs) if cs else float("nan"),
            "recall": len(m) / len(ts) if ts else float("nan"),
            "length_error_mean_m": float(np.nanmean(np.abs(dl))) if len(m) else float("nan"),
            "length_error_max_m": float(np.nanmax(np.abs(dl))) if len(m) else float("nan"),
            "speed_error_mean_km_h": float(np.mean(np.abs(dv)) * 3.6) if len(m) else float("nan"),
            "speed_error_max_km_h": float(np.max(np.abs(dv)) * 3.6) if len(m) else float("nan"),
        }
    return out
