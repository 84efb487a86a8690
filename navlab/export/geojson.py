"""GeoJSON track (``track_<kind>.geojson``, RFC 7946) for GIS and web maps.

A FeatureCollection: the first Feature is the track, a LineString of ``[longitude, latitude,
height]`` positions (RFC 7946 section 3.1.1 axis order: longitude first, decimal degrees on WGS-84;
height = -depth, metres above the ellipsoid), cut into a MultiLineString at the antimeridian
(section 3.1.9) with an interpolated point on +-180 deg on both sides.  Then one Point Feature per
exported epoch with the properties of the CSV export (:mod:`navlab.export.csv`): time, attitude in
degrees, v_EB_B and the std devs.  Decimated with ``every`` seconds; numbers with 17 significant
digits; NaN becomes ``null``.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from navlab.core.datafiles import format_matrix, write_many
from navlab.export.csv import csv_table
from navlab.export.gpstime import iso_utc
from navlab.export.solution import Solution, every_s_indices


def _numbers(table: np.ndarray) -> list[list[str]]:
    """Rows of ``table`` as JSON number tokens (17 significant digits, null for NaN/inf)."""
    txt = format_matrix(table).replace(b"-inf", b"null").replace(b"inf", b"null")
    txt = txt.replace(b"nan", b"null").decode("ascii")
    return [ln.split(" ") for ln in txt.split("\n")[:-1]]


def split_antimeridian(lon_deg: np.ndarray, lat_deg: np.ndarray, h: np.ndarray) -> list[np.ndarray]:
    """The track as a list of (M, 3) [lon, lat, h] parts, cut where consecutive longitudes jump by
    more than 180 deg (the shorter way crosses +-180); lat and h interpolated linearly at the cut."""
    pos = np.column_stack([lon_deg, lat_deg, h])
    jumps = np.flatnonzero(np.abs(np.diff(lon_deg)) > 180.0)
    parts, start = [], 0
    for k in jumps:
        a, b = pos[k], pos[k + 1]
        east = a[0] > b[0]                       # crossing eastwards: a near +180, b near -180
        edge = 180.0 if east else -180.0
        b_unwrapped = b[0] + (360.0 if east else -360.0)
        f = (edge - a[0]) / (b_unwrapped - a[0])
        mid = a[1:] + f * (b[1:] - a[1:])
        parts.append(np.vstack([pos[start:k + 1], np.r_[edge, mid]]))
        pos = pos.copy()
        pos[k] = np.r_[-edge, mid]               # the next part starts on the other side
        start = k
    parts.append(pos[start:])
    return parts


def geojson_text(sol: Solution, kind: str, every: float | None = None) -> str:
    """The GeoJSON document of ``sol`` decimated to one point per ``every`` s (None: all)."""
    sel = sol.select(every_s_indices(sol.t, every))
    names, table = csv_table(sel)
    lon, lat, h = np.degrees(sel.long), np.degrees(sel.lat), -np.asarray(sel.z, dtype=float)
    parts = split_antimeridian(lon, lat, h)
    rows = lambda p: ",".join("[" + ",".join(r) + "]" for r in _numbers(p))  # noqa: E731
    if len(parts) == 1:
        geom = '{"type":"LineString","coordinates":[' + rows(parts[0]) + "]}"
    else:
        geom = ('{"type":"MultiLineString","coordinates":['
                + ",".join("[" + rows(p) + "]" for p in parts) + "]}")
    iso = iso_utc(sel.t_unix).tolist()
    props = {"name": f"navlab track ({kind}, {sol.source})", "source": sol.source, "kind": kind,
             "time_start_utc": iso[0], "time_end_utc": iso[-1], "n_points": len(sel),
             "every_s": every}
    feats = ['{"type":"Feature","geometry":' + geom + ',"properties":' + json.dumps(props) + "}"]
    keys = [json.dumps(n) for n in names]
    coords = _numbers(np.column_stack([lon, lat, h]))
    for t_iso, c, vals in zip(iso, coords, _numbers(table)):
        p = ",".join(f"{k}:{v}" for k, v in zip(keys, vals))
        feats.append('{"type":"Feature","geometry":{"type":"Point","coordinates":[' + ",".join(c)
                     + ']},"properties":{"time_utc":"' + t_iso + '",' + p + "}}")
    return '{"type":"FeatureCollection","features":[\n' + ",\n".join(feats) + "\n]}\n"


def write_geojson(workdir: str | Path, sol: Solution, kind: str,
                  every: float | None = None) -> list[Path]:
    """Write ``track_<kind>.geojson`` into ``workdir`` atomically; returns [path]."""
    return write_many([(Path(workdir) / f"track_{kind}.geojson", geojson_text(sol, kind, every))])


def read_geojson(path: str | Path) -> dict[str, np.ndarray]:
    """The Point features of a navlab GeoJSON track: ``lon_deg``, ``lat_deg``, ``height_m`` and
    every numeric property (NaN for null), plus ``time_utc`` strings."""
    doc = json.loads(Path(path).read_text(encoding="utf-8"))
    pts = [f for f in doc["features"] if f["geometry"]["type"] == "Point"]
    out = {"lon_deg": np.array([f["geometry"]["coordinates"][0] for f in pts], dtype=float),
           "lat_deg": np.array([f["geometry"]["coordinates"][1] for f in pts], dtype=float),
           "height_m": np.array([f["geometry"]["coordinates"][2] for f in pts], dtype=float),
           "time_utc": np.array([f["properties"]["time_utc"] for f in pts])}
    if pts:
        for k in pts[0]["properties"]:
            if k != "time_utc":
                out[k] = np.array([np.nan if f["properties"][k] is None else f["properties"][k]
                                   for f in pts], dtype=float)
    return out
