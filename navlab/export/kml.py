"""KML track (``track_<kind>.kml``, OGC KML 2.2) for Google Earth and QGIS.

One Document with two Placemarks: ``track`` (a LineString, tessellated and clamped to the ground, which
every KML reader draws) and ``timed track`` (a ``gx:Track`` of the Google extension namespace: one
``<when>`` ISO-8601 UTC time and one ``<gx:coord>`` per point, for Google Earth's time slider).
Coordinates are ``longitude,latitude,height`` in decimal degrees (WGS-84) and metres, height = -depth
above the ellipsoid (KML's own altitude reference is mean sea level, hence clampToGround).  Decimated
with ``every`` seconds; numbers with 17 significant digits.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path
from xml.sax.saxutils import escape

import numpy as np

from navlab.core.datafiles import format_matrix, write_many
from navlab.export.gpstime import iso_utc, parse_iso_utc
from navlab.export.solution import Solution, every_s_indices

KML_NS = "http://www.opengis.net/kml/2.2"
GX_NS = "http://www.google.com/kml/ext/2.2"


def kml_text(sol: Solution, kind: str, every: float | None = None) -> str:
    """The KML document of ``sol`` decimated to one point per ``every`` s (None: all)."""
    sel = sol.select(every_s_indices(sol.t, every))
    xyz = np.column_stack([np.degrees(sel.long), np.degrees(sel.lat), -np.asarray(sel.z, float)])
    lines = format_matrix(xyz).decode("ascii").split("\n")[:-1]
    coords = "\n".join(ln.replace(" ", ",") for ln in lines)
    whens = "\n".join(f"<when>{s}</when>" for s in iso_utc(sel.t_unix).tolist())
    gx = "\n".join(f"<gx:coord>{ln}</gx:coord>" for ln in lines)
    name = escape(f"navlab track ({kind}, {sol.source})")
    return (f'<?xml version="1.0" encoding="UTF-8"?>\n'
            f'<kml xmlns="{KML_NS}" xmlns:gx="{GX_NS}">\n<Document>\n<name>{name}</name>\n'
            '<Style id="navlab"><LineStyle><color>ff0000ff</color><width>2</width></LineStyle>'
            '</Style>\n'
            f'<Placemark>\n<name>track</name>\n<styleUrl>#navlab</styleUrl>\n<LineString>\n'
            '<tessellate>1</tessellate>\n<altitudeMode>clampToGround</altitudeMode>\n'
            f'<coordinates>\n{coords}\n</coordinates>\n</LineString>\n</Placemark>\n'
            '<Placemark>\n<name>timed track</name>\n<styleUrl>#navlab</styleUrl>\n<gx:Track>\n'
            f'<altitudeMode>clampToGround</altitudeMode>\n{whens}\n{gx}\n</gx:Track>\n</Placemark>\n'
            '</Document>\n</kml>\n')


def write_kml(workdir: str | Path, sol: Solution, kind: str, every: float | None = None) -> list[Path]:
    """Write ``track_<kind>.kml`` into ``workdir`` atomically; returns [path]."""
    return write_many([(Path(workdir) / f"track_{kind}.kml", kml_text(sol, kind, every))])


def read_kml(path: str | Path) -> dict[str, np.ndarray]:
    """The timed track of a navlab KML file: ``t_unix`` (N,), ``lon_deg``, ``lat_deg``, ``height_m``;
    and ``line`` (M, 3), the LineString coordinates."""
    root = ET.parse(path).getroot()
    ns = {"k": KML_NS, "gx": GX_NS}
    line = root.find(".//k:LineString/k:coordinates", ns)
    pts = np.array([[float(v) for v in c.split(",")] for c in line.text.split()]).reshape(-1, 3)
    track = root.find(".//gx:Track", ns)
    when = [w.text.strip() for w in track.findall("k:when", ns)]
    gxc = np.array([[float(v) for v in c.text.split()] for c in track.findall("gx:coord", ns)])
    gxc = gxc.reshape(-1, 3)
    return {"t_unix": parse_iso_utc(when) if when else np.zeros(0), "lon_deg": gxc[:, 0],
            "lat_deg": gxc[:, 1], "height_m": gxc[:, 2], "line": pts}
