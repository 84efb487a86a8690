"""Each export format read back with a standard reader equals the saved results (issue 7)."""

from __future__ import annotations

import csv
import datetime as dt
import json
import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest
import scipy.io

from navlab.core.errors import ConfigError, NavlabWarning
from navlab.export.run import run_export
from navlab.export.synthetic import make_synthetic_est_store
from navlab.core.results import load_results

nvector = pytest.importorskip("nvector")
R_Ee = nvector.E_rotation("E")          # NavLab E axes

# degrees in the file: rad -> deg -> rad rounds twice, so angles agree to 2 ulp (rtol 4.5e-16)
ALL = ("txt", "sbet", "csv", "geojson", "kml", "mat")
START = 1.7e9 + 0.25


def wrap(a):
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


def lat_long(n_E):
    """Latitude, longitude of n-vectors (N,3) with the nvector package (the oracle)."""
    lat, lon = nvector.n_E2lat_lon(np.asarray(n_E).T, R_Ee=R_Ee)
    return np.ravel(lat), np.ravel(lon)


@pytest.fixture(scope="module")
def wd(tmp_path_factory):
    d = tmp_path_factory.mktemp("export")
    make_synthetic_est_store(d, duration=900.0, rate_hz=4.0, start_time=START, speed=4.0)
    run_export(d, formats=ALL)
    return d


@pytest.fixture(scope="module")
def res(wd):
    return load_results(wd)


def test_synthetic_store_exercises_the_wraps(res):
    yaw, wa = np.asarray(res["sav_yaw_smooth"]), np.asarray(res["sav_wander_azimuth_smooth"])
    assert np.any(np.abs(np.diff(yaw)) > np.pi) and np.any(np.abs(np.diff(wa)) > np.pi)


def test_d1_text_files_equal_the_results(wd, res):
    lat, lon = lat_long(res["sav_n_E_smooth"])
    p = np.loadtxt(wd / "position_smooth.txt")
    a = np.loadtxt(wd / "attitude_smooth.txt")
    v = np.loadtxt(wd / "velocity_smooth.txt")
    t = START + np.asarray(res["KF_tv"])
    for m in (p, a, v):
        assert m.shape == (t.size, 4)
        np.testing.assert_array_equal(m[:, 0], t)
    np.testing.assert_allclose(p[:, 1], lat, rtol=0, atol=1e-15)
    np.testing.assert_allclose(p[:, 2], lon, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(p[:, 3], res["sav_z_smooth"])
    np.testing.assert_array_equal(a[:, 1:], np.column_stack([res[f"sav_{k}_smooth"] for k in
                                                            ("roll", "pitch", "yaw")]))
    np.testing.assert_array_equal(v[:, 1:], res["sav_v_EB_B_smooth"])


SBET = np.dtype([(n, "<f8") for n in (
    "time lat lon alt vx vy vz roll pitch heading wander ax ay az wx wy wz".split())])
SMRMSG = np.dtype([(n, "<f8") for n in "time n e d vn ve vd roll pitch heading".split()])


def gps_sow(t_unix):
    """Seconds of GPS week, from datetime arithmetic: GPS = UTC + 18 s (since 2017-01-01)."""
    epoch = dt.datetime(1980, 1, 6, tzinfo=dt.timezone.utc).timestamp()
    return np.mod(np.asarray(t_unix) - epoch + 18.0, 604800.0)


def test_sbet_records_read_with_a_structured_dtype(wd, res):
    raw = (wd / "sbet_smooth.out").read_bytes()
    t = START + np.asarray(res["KF_tv"])
    assert len(raw) == 136 * t.size
    r = np.fromfile(wd / "sbet_smooth.out", dtype=SBET)
    np.testing.assert_allclose(r["time"], gps_sow(t), rtol=0, atol=1e-9)
    lat, lon = lat_long(res["sav_n_E_smooth"])
    np.testing.assert_allclose(r["lat"], lat, rtol=0, atol=1e-15)
    np.testing.assert_allclose(r["lon"], lon, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(r["alt"], -np.asarray(res["sav_z_smooth"]))
    np.testing.assert_array_equal(r["roll"], res["sav_roll_smooth"])
    np.testing.assert_array_equal(r["pitch"], res["sav_pitch_smooth"])
    # the header's identity: true heading = platform heading - wander angle
    yaw = np.asarray(res["sav_yaw_smooth"])
    assert np.max(np.abs(wrap(r["heading"] - r["wander"] - yaw))) < 1e-14
    assert np.all(np.abs(r["heading"]) <= np.pi) and np.all(np.abs(r["wander"]) <= np.pi)
    np.testing.assert_allclose(wrap(-r["wander"] - res["sav_wander_azimuth_smooth"]), 0, atol=1e-15)
    # wander-frame velocity rotated to north-east-down equals R_NB v_EB_B (nvector's zyx2R)
    alpha = -r["wander"]
    v_L = np.column_stack([r["vx"], r["vy"], r["vz"]])
    c, s = np.cos(alpha), np.sin(alpha)
    v_N = np.column_stack([c * v_L[:, 0] - s * v_L[:, 1], s * v_L[:, 0] + c * v_L[:, 1], v_L[:, 2]])
    v_B = np.asarray(res["sav_v_EB_B_smooth"])
    ref = np.array([nvector.zyx2R(y, p, q) @ vb for y, p, q, vb in
                    zip(yaw, res["sav_pitch_smooth"], res["sav_roll_smooth"], v_B)])
    np.testing.assert_allclose(v_N, ref, rtol=0, atol=1e-13)


def test_smrmsg_records(wd, res):
    m = np.fromfile(wd / "smrmsg_smooth.out", dtype=SMRMSG)
    assert m.size == np.asarray(res["KF_tv"]).size
    np.testing.assert_array_equal(m["n"], res["sav_std_north_smooth"])
    np.testing.assert_array_equal(m["e"], res["sav_std_east_smooth"])
    np.testing.assert_array_equal(m["d"], res["sav_std_z_smooth"])
    arcmin = 180.0 / np.pi * 60.0
    for k, name in (("roll", "roll"), ("pitch", "pitch"), ("heading", "yaw")):
        np.testing.assert_allclose(m[k], np.asarray(res[f"sav_std_{name}_smooth"]) * arcmin,
                                   rtol=1e-15)
    # velocity: north/east from the L-axis std devs and the wander azimuth (diagonal rotation)
    s_L = np.asarray(res["sav_std_dv_L_smooth"])
    wa = np.asarray(res["sav_wander_azimuth_smooth"])
    np.testing.assert_allclose(m["vn"] ** 2 + m["ve"] ** 2, s_L[:, 0] ** 2 + s_L[:, 1] ** 2,
                               rtol=1e-14)
    np.testing.assert_array_equal(m["vd"], s_L[:, 2])
    at_zero = np.abs(np.sin(wa)) < 1e-3
    assert not at_zero.any() or np.allclose(m["vn"][at_zero], s_L[at_zero, 0], rtol=1e-5)


def test_csv_read_with_the_csv_module(wd, res):
    with open(wd / "navigation_smooth.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == np.asarray(res["KF_tv"]).size
    t = START + np.asarray(res["KF_tv"])
    iso = np.array([dt.datetime.fromisoformat(r["time_utc"].replace("Z", "+00:00")).timestamp()
                    for r in rows])
    np.testing.assert_allclose(iso, t, rtol=0, atol=5e-7 + 2.4e-7)  # half a microsecond + the double spacing at 1.7e9 s
    col = lambda k: np.array([float(r[k]) for r in rows])  # noqa: E731
    np.testing.assert_array_equal(col("t_unix"), t)
    lat, lon = lat_long(res["sav_n_E_smooth"])
    np.testing.assert_allclose(np.radians(col("lat_deg")), lat, rtol=4.5e-16, atol=0)
    np.testing.assert_allclose(np.radians(col("long_deg")), lon, rtol=4.5e-16, atol=0)
    np.testing.assert_array_equal(col("depth_m"), res["sav_z_smooth"])
    head = col("heading_deg")
    assert head.min() >= 0.0 and head.max() < 360.0
    assert np.max(np.abs(wrap(np.radians(head) - res["sav_yaw_smooth"]))) < 1e-14
    np.testing.assert_allclose(np.radians(col("roll_deg")), res["sav_roll_smooth"], rtol=1e-15)
    for i, a in enumerate("xyz"):
        np.testing.assert_array_equal(col(f"v_EB_B_{a}_mps"), res["sav_v_EB_B_smooth"][:, i])
    np.testing.assert_array_equal(col("std_north_m"), res["sav_std_north_smooth"])
    np.testing.assert_allclose(np.radians(col("std_heading_deg")), res["sav_std_yaw_smooth"],
                               rtol=1e-15)


def check_rfc7946(doc):
    """Structure rules of RFC 7946 that apply to a FeatureCollection of LineString/Point."""
    assert doc["type"] == "FeatureCollection" and isinstance(doc["features"], list)
    assert "crs" not in doc                                    # section 4: no crs member

    def position(p):
        assert isinstance(p, list) and len(p) in (2, 3)
        assert all(isinstance(v, (int, float)) and math.isfinite(v) for v in p)
        assert -180.0 <= p[0] <= 180.0 and -90.0 <= p[1] <= 90.0     # lon first, then lat

    for f in doc["features"]:
        assert f["type"] == "Feature" and "properties" in f and "geometry" in f
        g = f["geometry"]
        if g["type"] == "Point":
            position(g["coordinates"])
        elif g["type"] == "LineString":
            assert len(g["coordinates"]) >= 2
            for p in g["coordinates"]:
                position(p)
        elif g["type"] == "MultiLineString":
            for line in g["coordinates"]:
                assert len(line) >= 2
                for p in line:
                    position(p)
                lon = np.array([p[0] for p in line])
                assert np.all(np.abs(np.diff(lon)) <= 180.0)    # 3.1.9: no part spans 180
        else:
            raise AssertionError(g["type"])


def test_geojson_structure_and_values(wd, res):
    doc = json.loads((wd / "track_smooth.geojson").read_text())
    check_rfc7946(doc)
    pts = [f for f in doc["features"] if f["geometry"]["type"] == "Point"]
    line = doc["features"][0]["geometry"]["coordinates"]
    assert len(pts) == len(line) == np.asarray(res["KF_tv"]).size
    lat, lon = lat_long(res["sav_n_E_smooth"])
    c = np.array([f["geometry"]["coordinates"] for f in pts])
    np.testing.assert_allclose(np.radians(c[:, 0]), lon, rtol=4.5e-16)
    np.testing.assert_allclose(np.radians(c[:, 1]), lat, rtol=4.5e-16)
    np.testing.assert_array_equal(c[:, 2], -np.asarray(res["sav_z_smooth"]))
    np.testing.assert_array_equal(np.array(line), c)
    np.testing.assert_array_equal([f["properties"]["t_unix"] for f in pts],
                                  START + np.asarray(res["KF_tv"]))


def test_kml_read_with_an_xml_parser(wd, res):
    ns = {"k": "http://www.opengis.net/kml/2.2", "gx": "http://www.google.com/kml/ext/2.2"}
    root = ET.parse(wd / "track_smooth.kml").getroot()
    coords = root.find(".//k:LineString/k:coordinates", ns).text.split()
    c = np.array([[float(v) for v in s.split(",")] for s in coords])
    lat, lon = lat_long(res["sav_n_E_smooth"])
    np.testing.assert_allclose(np.radians(c[:, 0]), lon, rtol=4.5e-16)
    np.testing.assert_allclose(np.radians(c[:, 1]), lat, rtol=4.5e-16)
    np.testing.assert_array_equal(c[:, 2], -np.asarray(res["sav_z_smooth"]))
    when = [dt.datetime.fromisoformat(w.text.replace("Z", "+00:00")).timestamp()
            for w in root.findall(".//gx:Track/k:when", ns)]
    np.testing.assert_allclose(when, START + np.asarray(res["KF_tv"]), rtol=0, atol=5e-7 + 2.4e-7)  # half a microsecond + the double spacing at 1.7e9 s
    gx = np.array([[float(v) for v in e.text.split()] for e in root.findall(".//gx:coord", ns)])
    np.testing.assert_array_equal(gx, c)


def test_mat_column_per_time(wd, res):
    m = scipy.io.loadmat(wd / "matlab.mat")
    n = np.asarray(res["KF_tv"]).size
    assert m["sav_n_E_smooth"].shape == (3, n)
    np.testing.assert_array_equal(m["sav_n_E_smooth"], np.asarray(res["sav_n_E_smooth"]).T)
    assert m["sav_z_smooth"].shape == (1, n) and m["KF_tv"].shape == (1, n)
    np.testing.assert_array_equal(m["sav_v_EB_B_KF_u"][:, 7], res["sav_v_EB_B_KF_u"][7])
    lat, lon = nvector.n_E2lat_lon(m["sav_n_E_smooth"][:, :1], R_Ee=R_Ee)   # (:,1) in Matlab
    assert abs(float(lat[0]) - float(lat_long(res["sav_n_E_smooth"][:1])[0][0])) < 1e-15
    assert float(m["start_time"][0, 0]) == START
    assert set(res) <= set(m)


def test_realtime_interval_and_decimation(tmp_path):
    make_synthetic_est_store(tmp_path, duration=120.0, rate_hz=10.0, start_time=START)
    files = run_export(tmp_path, formats=["csv", "geojson", "kml", "sbet", "mat"], realtime=True,
                       interval=(20.0, 80.0), every=2.5)
    names = sorted(p.name for p in files)
    assert names == ["matlab.mat", "navigation_realtime.csv", "sbet_realtime.out",
                     "smrmsg_realtime.out", "track_realtime.geojson", "track_realtime.kml"]
    res = load_results(tmp_path)
    tv = np.asarray(res["KF_tv"])
    inside = (tv >= 20.0) & (tv <= 80.0)
    with open(tmp_path / "navigation_realtime.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    np.testing.assert_array_equal([float(r["depth_m"]) for r in rows],
                                  np.asarray(res["sav_z_KF_u"])[inside])
    doc = json.loads((tmp_path / "track_realtime.geojson").read_text())
    check_rfc7946(doc)
    t = np.array([f["properties"]["t_unix"] for f in doc["features"][1:]])
    assert t[0] == START + tv[inside][0] and t[-1] == START + tv[inside][-1]
    d = np.diff(t[:-1])                       # 10 Hz with up to 0.02 s jitter, bins of 2.5 s
    assert np.all(d > 2.5 - 0.15) and np.all(d < 2.5 + 0.15) and t.size == 25
    m = scipy.io.loadmat(tmp_path / "matlab.mat")
    np.testing.assert_array_equal(m["KF_tv"].ravel(), tv[inside])
    np.testing.assert_array_equal(m["sav_z_KF_u"].ravel(), np.asarray(res["sav_z_KF_u"])[inside])


def test_antimeridian_split(tmp_path):
    make_synthetic_est_store(tmp_path, duration=300.0, rate_hz=2.0, start_time=START,
                             long0=np.radians(179.999), lat0=np.radians(-10.0), radius=300.0)
    run_export(tmp_path, formats=["geojson"])
    doc = json.loads((tmp_path / "track_smooth.geojson").read_text())
    check_rfc7946(doc)
    g = doc["features"][0]["geometry"]
    assert g["type"] == "MultiLineString" and len(g["coordinates"]) >= 2
    ends = [line[-1][0] for line in g["coordinates"][:-1]]
    starts = [line[0][0] for line in g["coordinates"][1:]]
    assert all(abs(e) == 180.0 for e in ends) and all(s == -e for s, e in zip(starts, ends))


def test_naveq_only_and_errors(tmp_path):
    make_synthetic_est_store(tmp_path, duration=30.0, naveq_only=True, start_time=START)
    with pytest.raises(ConfigError, match="--realtime"):
        run_export(tmp_path)
    with pytest.warns(NavlabWarning, match="smrmsg"):
        files = run_export(tmp_path, formats=["sbet", "csv"], realtime=True)
    assert sorted(p.name for p in files) == ["navigation_realtime.csv", "sbet_realtime.out"]
    head = (tmp_path / "navigation_realtime.csv").read_text().splitlines()[0]
    assert "std_north_m" not in head
    for kw, key in ((dict(formats=["shp"]), "--format"), (dict(every=0.0), "--every"),
                    (dict(interval=(5.0, 1.0)), "--interval"),
                    (dict(interval=(1e6, 2e6), realtime=True), "--interval"),
                    (dict(time_system="tai"), "--time-system")):
        with pytest.raises(ConfigError) as exc:
            run_export(tmp_path, **kw)
        assert exc.value.key == key


def test_no_results(tmp_path):
    with pytest.raises(ConfigError, match="navlab-est"):
        run_export(tmp_path)
