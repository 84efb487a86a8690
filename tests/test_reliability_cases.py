"""Issue 12, case by case: bad input gives one clear line and exit code 2 (and ``data/`` stays
byte-identical), or a documented warning; never a silent wrong result.

Each test runs the command line in-process (``navlab.cli.main_*``) on a copy of one short
simulated and estimated working directory (templates, 30 s)."""

from __future__ import annotations

import math
import os
import stat
from pathlib import Path

import numpy as np
import pytest

from navlab import cli
from reliability_helpers import copy_workdir, set_ini, simulated, snapshot


@pytest.fixture(scope="module")
def base(tmp_path_factory):
    return simulated(tmp_path_factory.mktemp("rel") / "wd")


@pytest.fixture
def wd(base, tmp_path):
    return copy_workdir(base, tmp_path / "wd")


def _run(main, wd, capsys, *extra):
    code = main(["-C", str(wd), "-q", *extra])
    out = capsys.readouterr()
    return code, out.out, out.err


def _one_error(err: str, prog: str) -> str:
    lines = [ln for ln in err.splitlines() if ln.startswith(f"{prog}: error: ")]
    assert len(lines) == 1, err
    return lines[0]


def _damage_line(path: Path, row: int, text: str) -> None:
    lines = path.read_text().splitlines(True)
    lines[row] = text + "\n"
    path.write_text("".join(lines))


def _refused(wd, capsys, main, prog, *extra):
    """Run, expect exit 2 with one error line, and data/ byte-identical; returns the line."""
    before = snapshot(wd / "data")
    code, _, err = _run(main, wd, capsys, *extra)
    assert code == 2, err
    line = _one_error(err, prog)
    assert snapshot(wd / "data") == before
    return line


# ----------------------------------------------------------------- data files (rows 1-3) ----
def test_truncated_last_number_is_refused_naming_the_line(wd, capsys):
    p = wd / "data" / "sav_delta_v_acc_m.txt"
    data = p.read_bytes()
    p.write_bytes(data[:-9])                      # cut inside the last number, no line break
    n_lines = p.read_bytes().count(b"\n") + 1
    line = _refused(wd, capsys, cli.main_est, "navlab-est", "--no-plot")
    assert f"sav_delta_v_acc_m.txt:{n_lines}: " in line and "does not end with a line break" in line
    log = (wd / "estimator_log.txt").read_text().rstrip().splitlines()
    assert log[-1].startswith("ERROR: ") and "does not end with a line break" in log[-1]


def test_1e300_in_the_DVL_file_is_refused_naming_file_line(wd, capsys):
    _damage_line(wd / "data" / "sav_v_EB_B_DVL_m.txt", 7, "1e300 0 0")
    line = _refused(wd, capsys, cli.main_est, "navlab-est", "--no-plot")
    assert "sav_v_EB_B_DVL_m.txt:8: speed 1e+300 m/s is outside the physical range" in line


@pytest.mark.parametrize("name, what", [("sav_delta_theta_gyro_m.txt", "angular rate"),
                                        ("sav_delta_v_acc_m.txt", "specific force")])
def test_1e300_in_an_IMU_increment_is_refused_before_the_filter(wd, capsys, name, what):
    _damage_line(wd / "data" / name, 100, "0 1e300 0")
    line = _refused(wd, capsys, cli.main_est, "navlab-est", "--no-plot")
    assert f"{name}:101: {what}" in line and "1e+301" in line   # increment / 0.1 s


@pytest.mark.parametrize("name, row, text, match", [
    ("sav_z_depthm_m.txt", 3, "20000", "depth 20000 m is outside the physical range [-10000, 12000]"),
    ("sav_n_E_posm_m.txt", 2, "0.5 0.5 0.5", "|n-vector length - 1| 0.133975 is outside"),
    ("sav_yaw_north_cmps_m.txt", 4, "180", "yaw 180 rad"),
    ("DVL_tv.txt", -1, "1e300", "time 1e+300 s is beyond 1e+10 s"),
])
def test_other_values_outside_their_physical_range(wd, capsys, name, row, text, match):
    _damage_line(wd / "data" / name, row, text)
    n = len((wd / "data" / name).read_text().splitlines())
    line = _refused(wd, capsys, cli.main_est, "navlab-est", "--no-plot")
    assert f"{name}:{row % n + 1}: " in line and match in line


def test_time_decreasing_message_prints_plain_numbers(wd, capsys):
    p = wd / "data" / "DVL_tv.txt"
    t = p.read_text().splitlines()
    t[9], t[10] = t[10], t[9]
    p.write_text("\n".join(t) + "\n")
    line = _refused(wd, capsys, cli.main_est, "navlab-est", "--no-plot")
    assert "DVL_tv.txt:11: time vector not strictly increasing: t = 9.0 follows t = 10.0" in line
    assert "np." not in line


# --------------------------------------------------------------------- trajrate (rows 4-5) ----
def _patch_trajrate(wd, old, new):
    p = wd / "trajrate.py"
    s = p.read_text()
    assert old in s
    p.write_text(s.replace(old, new))


def test_trajrate_rate_1e300_is_refused_with_time_and_value(wd, capsys):
    _patch_trajrate(wd, "v_EB_B_d_a = (0.0, 0.0, 0.0)\n",
                    "v_EB_B_d_a = (0.0, 0.0, 0.0) if t < 12.5 else (0.0, 1e300, 0.0)\n")
    line = _refused(wd, capsys, cli.main_sim, "navlab-sim", "--no-plot")
    assert "trajrate.py: at t = 12.5 s" in line and "v_EB_B_d_a = [0.0, 1e+300, 0.0]" in line
    assert "50 g" in line


def test_trajrate_in_degrees_is_refused(wd, capsys):
    _patch_trajrate(wd, "omg_LB_B_a = tuple(math.radians(w) for w in omg_LB_B_a_deg)",
                    "omg_LB_B_a = tuple(w * 10 for w in omg_LB_B_a_deg)")
    line = _refused(wd, capsys, cli.main_sim, "navlab-sim", "--no-plot")
    assert "omg_LB_B_a" in line and "2000 deg/s" in line


@pytest.mark.parametrize("where", ["call", "load"])
def test_trajrate_sys_exit_is_an_error_naming_trajrate(wd, capsys, where):
    if where == "call":
        _patch_trajrate(wd, '    v_EB_B_d_a = (0.0, 0.0, 0.0)\n',
                        '    v_EB_B_d_a = (0.0, 0.0, 0.0)\n    if t > 5:\n        import sys\n'
                        '        sys.exit(0)\n')
    else:
        (wd / "trajrate.py").write_text((wd / "trajrate.py").read_text() + "\nexit(0)\n")
    line = _refused(wd, capsys, cli.main_sim, "navlab-sim", "--no-plot")
    assert "trajrate.py:" in line and "sys.exit(0) (SystemExit)" in line
    if where == "call":
        assert "at t = 5.1 s" in line


# ------------------------------------------------------------------ warnings and logs (rows 7-8) ----
def test_estimator_ini_typo_and_duplicate_are_shown_and_logged(wd, capsys):
    with open(wd / "estimator.ini", "a") as fh:
        fh.write("\nmake_smothed_estimates = 1\nskip_estimation_plot = 1\n")
    code, _, err = _run(cli.main_est, wd, capsys, "--no-plot")
    assert code == 0
    log = (wd / "estimator_log.txt").read_text()
    for text in ("make_smothed_estimates: unknown key in estimator.ini, ignored; did you mean "
                 "'make_smoothed_estimates'?", "skip_estimation_plot is given twice"):
        assert sum(text in ln for ln in err.splitlines() if ln.startswith("WARNING: ")) == 1, err
        assert f"WARNING: " in log and text in log


def test_simulator_ini_warning_is_shown_and_logged_the_same_way(wd, capsys):
    with open(wd / "simulator.ini", "a") as fh:
        fh.write("\nrandom_sed = 3\n")
    code, _, err = _run(cli.main_sim, wd, capsys, "--no-plot")
    assert code == 0
    text = "random_sed: unknown key in simulator.ini, ignored; did you mean 'random_seed'?"
    assert any(ln.startswith("WARNING: ") and text in ln for ln in err.splitlines())
    assert text in (wd / "simulator_log.txt").read_text()


@pytest.mark.parametrize("main, log", [(cli.main_sim, "simulator_log.txt"),
                                       (cli.main_est, "estimator_log.txt")])
def test_a_failed_run_writes_its_error_line_into_the_log(wd, capsys, main, log):
    set_ini(wd / ("simulator.ini" if log.startswith("sim") else "estimator.ini"),
            **({"h": "-1"} if log.startswith("sim") else {"n_of_k_KF_per_reset": "-3"}))
    code, _, err = _run(main, wd, capsys, "--no-plot")
    assert code == 2
    line = _one_error(err, "navlab-sim" if log.startswith("sim") else "navlab-est")
    last = (wd / log).read_text().rstrip().splitlines()[-1]
    assert last == "ERROR: " + line.split(": error: ", 1)[1]


# ------------------------------------------------------------------------- ini bytes (rows 9-10) ----
@pytest.mark.parametrize("encoding", ["utf-16", "utf-16-le", "utf-16-be"])
def test_utf16_ini_is_read(wd, base, capsys, encoding):
    p = wd / "simulator.ini"
    p.write_bytes(p.read_text().replace("\n", "\r\n").encode(encoding))
    code, _, err = _run(cli.main_sim, wd, capsys, "--no-plot")
    assert code == 0, err
    for name in ("IMU_tv.txt", "sav_v_EB_B_DVL_m.txt"):
        assert (wd / "data" / name).read_bytes() == (base / "data" / name).read_bytes()


def test_random_bytes_named_Simulator_ini_is_not_a_text_file(wd, capsys):
    (wd / "simulator.ini").unlink()
    (wd / "Simulator.ini").write_bytes(np.random.default_rng(3).bytes(4000))
    line = _refused(wd, capsys, cli.main_sim, "navlab-sim", "--no-plot")
    assert "Simulator.ini:" in line and "not a text file" in line


# ------------------------------------------------------------------ simulator warnings (7, 9) ----
def test_DVL_step_not_a_multiple_of_h_warns(wd, capsys):
    set_ini(wd / "DVL_sim.ini", h_DVL=0.25)
    code, _, err = _run(cli.main_sim, wd, capsys, "--no-plot")
    assert code == 0
    warn = [ln for ln in err.splitlines() if "h_DVL = 0.25 s is not a whole multiple" in ln]
    assert len(warn) == 1 and "DVL_sim.ini:" in warn[0] and "0.2 and 0.3 s" in warn[0]
    t = np.loadtxt(wd / "data" / "DVL_tv.txt")
    assert np.allclose(t[:5], [0, 0.2, 0.5, 0.8, 1.0])          # what the warning describes


def test_desired_times_off_the_grid_warn(wd, capsys):
    set_ini(wd / "DVL_sim.ini", DVL_tv_from_file=1)
    (wd / "DVL_tv_desired.txt").write_text("0\n1.03\n1.04\n2\n50\n")
    code, _, err = _run(cli.main_sim, wd, capsys, "--no-plot")
    assert code == 0
    assert "2 of the 5 desired DVL times in DVL_tv_desired.txt are not simulator epochs" in err
    assert "1 desired DVL times fall on a simulator epoch that already has one" in err
    assert "1 desired DVL times are outside the run" in err


def test_vehicle_leaving_the_water_warns_with_the_time_span(wd, capsys):
    set_ini(wd / "simulator.ini", z=2)
    code, _, err = _run(cli.main_sim, wd, capsys, "--no-plot")
    assert code == 0
    z = np.load(wd / "data" / "results" / "sim" / "z.npy")
    t = np.load(wd / "data" / "results" / "sim" / "t.npy")
    first = t[np.argmax(z < 0)]
    lines = [ln for ln in err.splitlines() if "leaves the water" in ln]
    assert len(lines) == 1 and f"from {first:g} to" in lines[0], err
    assert "leaves the water" in (wd / "simulator_log.txt").read_text()


# ------------------------------------------------------------------ raw logs' preproc.ini (8) ----
def test_raw_logs_say_which_preproc_ini_and_preproc_uses_it(base, tmp_path, capsys):
    from navlab.templates import new_workdir
    sim = copy_workdir(base, tmp_path / "sim")
    assert not (sim / "preproc.ini").exists()
    code, _, err = _run(cli.main_sim, sim, capsys, "--no-plot", "--raw-logs", str(tmp_path / "logs"))
    assert code == 0, err
    log = (sim / "simulator_log.txt").read_text()
    assert "raw logs made without a preproc.ini" in log and "rawlogs_preproc.ini" in log
    real = tmp_path / "real"
    new_workdir("real", real)                    # HUGIN lever arms in its preproc.ini
    for f in (tmp_path / "logs").iterdir():
        (real / "data" / f.name).write_bytes(f.read_bytes())
    code, _, err = _run(cli.main_preproc, real, capsys, "--batch")
    assert code == 0, err
    assert "preproc.ini differs from rawlogs_preproc.ini in" in err and "p_Bref_BIMU_Bx" in err
    # no lever arm is compensated: the DVL comes back as simulated (to the log's 7 decimals)
    v_sim = np.loadtxt(sim / "data" / "sav_v_EB_B_DVL_m.txt")
    t_sim = np.loadtxt(sim / "data" / "DVL_tv.txt")
    v_pre = np.loadtxt(real / "data" / "sav_v_EB_B_DVL_m.txt")
    t_pre = np.loadtxt(real / "data" / "DVL_tv.txt")
    k = np.searchsorted(t_sim, t_pre)
    assert np.allclose(t_sim[k], t_pre, atol=1e-5) and np.abs(v_pre - v_sim[k]).max() < 1e-5


# --------------------------------------------------------------------------- navlab-new (10) ----
def test_new_workdir_files_get_the_umask_mode(tmp_path, capsys):
    old = os.umask(0o022)
    try:
        assert cli.main_new(["sim", str(tmp_path / "n"), "-q"]) == 0
        assert cli.main_new(["real", str(tmp_path / "r"), "-q"]) == 0
    finally:
        os.umask(old)
    for p in list((tmp_path / "n").glob("*.ini")) + list((tmp_path / "r").glob("*.ini")):
        assert stat.S_IMODE(p.stat().st_mode) == 0o644, p


# ------------------------------------------------------------------------------ export (2, 11) ----
def test_sbet_of_a_1970_run_warns_not_real_gps_time(wd, capsys):
    code, _, err = _run(cli.main_export, wd, capsys, "--format", "sbet")
    assert code == 0
    assert "before the GPS epoch 1980-01-06" in err and "not real GPS times" in err
    set_ini(wd / "simulator.ini", start_time_unix=1.7e9)
    assert _run(cli.main_sim, wd, capsys, "--no-plot")[0] == 0
    assert _run(cli.main_est, wd, capsys, "--no-plot")[0] == 0
    code, _, err = _run(cli.main_export, wd, capsys, "--format", "sbet")
    assert code == 0 and "GPS epoch" not in err


def test_export_refuses_nan_naming_variable_and_epoch(wd, capsys):
    p = wd / "data" / "results" / "est" / "sav_yaw_smooth.npy"
    a = np.load(p)
    a[40:] = np.nan
    np.save(p, a)
    t = np.load(wd / "data" / "results" / "est" / "KF_tv.npy")
    for fmt in ("txt", "csv", "kml", "sbet", "geojson", "mat"):
        before = snapshot(wd, skip=("data",))
        code, _, err = _run(cli.main_export, wd, capsys, "--format", fmt)
        assert code == 2, fmt
        line = _one_error(err, "navlab-export")
        assert "sav_yaw_smooth is NaN or infinite from epoch 40" in line, line
        if fmt != "mat":
            assert f"t = {t[40]:.6f} s" in line
        assert snapshot(wd, skip=("data",)) == before               # nothing written


# ------------------------------------------------------------------------------ figures (12) ----
def test_figure_45_title_and_table_alignment(wd, monkeypatch):
    import matplotlib
    matplotlib.use("Agg")
    from matplotlib.figure import Figure
    from navlab.plot.data import load_plot_data
    from navlab.plot.figures_summary import fig_summary_general
    monkeypatch.chdir(wd)
    fig = Figure(figsize=(10, 7.5))
    fig_summary_general(load_plot_data("."), fig)
    texts = [(t.get_position(), t.get_text()) for t in fig.texts]
    title = texts[0][1]
    assert title.startswith("Fig. 45: general summary") and title.endswith(Path(wd).resolve().name)
    assert not title.rstrip().endswith(".")
    # a column's header and cells: same x, same width, right-aligned (monospace)
    cols = {}
    for (x, _), s in texts:
        if x > 0.2:
            cols.setdefault(round(x, 3), []).append(s)
    assert len(cols) == 3
    for cells in cols.values():
        assert len({len(c) for c in cells}) == 1, cells
        assert all(c == c.rjust(len(c)) and not c.endswith(" ") for c in cells)
    heads = [cells[0].strip() for _, cells in sorted(cols.items())]
    assert heads == ["std KF_u", "std smooth", "KF model"]


def test_bands_say_1_sigma_and_3_sigma():
    import matplotlib
    matplotlib.use("Agg")
    from matplotlib.figure import Figure
    from navlab.plot.draw import plot_band
    ax = Figure().add_subplot()
    plot_band(ax, np.arange(5.0), np.ones(5), "std_KF", "KF_u std", sigmas=(1.0, 3.0))
    labels = [ln.get_label() for ln in ax.get_lines() if not ln.get_label().startswith("_")]
    assert labels == ["KF_u std +-1 sigma", "KF_u std +-3 sigma"]


def test_exported_attitude_legend_names_the_attitude_file(wd, capsys):
    import matplotlib
    matplotlib.use("Agg")
    from navlab.export.plot_exported import exported_figures
    from navlab.export.readers import read_d1_export
    assert _run(cli.main_export, wd, capsys)[0] == 0
    figs = exported_figures([read_d1_export(wd, "smooth")])
    legend = lambda f: [t.get_text() for t in f.axes[0].get_legend().get_texts()]  # noqa: E731
    assert legend(figs["attitude"]) == ["attitude_smooth.txt"]
    assert legend(figs["position"]) == ["position_smooth.txt"]
    assert legend(figs["velocity"]) == ["velocity_smooth.txt"]


def test_preproc_figures_keep_their_x_label_inside(tmp_path, monkeypatch):
    import matplotlib
    matplotlib.use("Agg")
    import navlab.preproc.figures as F
    drawn = []
    real = F._finish
    monkeypatch.setattr(F, "_finish", lambda fig, path, show: (fig.canvas.draw(),
                                                               drawn.append(fig),
                                                               real(fig, path, show))[2])
    t = np.linspace(0, 100, 50)
    for name, panels in (("DVL", {"v_EB_B": np.zeros((50, 3))}), ("depthm", {"depth": t})):
        F.plot_sensor(tmp_path, F.SensorPanels(name, t, panels, {k: "m" for k in panels}),
                      show=False)
        fig = drawn[-1]
        box = fig.axes[-1].xaxis.label.get_window_extent()
        assert box.y0 >= 0 and box.x0 >= 0 and box.x1 <= fig.bbox.width, (name, box)


def test_raw_log_last_line_without_line_break_is_skipped_and_reported(tmp_path):
    from navlab.preproc.rawlogs import RAW_FORMATS, read_raw_file
    rows = "1000.0 0 0 0 0 0 -0.0981\n1000.01 0 0 0 0 0 -0.0981\n1000.02 0 0 0 0 0 -1.970700610"
    p = tmp_path / "IMUInertialData0001.txt"
    p.write_text(rows)
    table, issues = read_raw_file(p, RAW_FORMATS["IMU"])
    assert len(table.sec) == 2
    assert [(i.kind, i.line) for i in issues] == [("truncated", 3)]
    p.write_text(rows + "e-05\n")
    table, issues = read_raw_file(p, RAW_FORMATS["IMU"])
    assert len(table.sec) == 3 and issues == []


def test_navlab_init_write_keeps_a_utf16_estimator_ini_utf16(wd, capsys):
    from navlab.core.ini import read_ini
    p = wd / "estimator.ini"
    p.write_bytes(p.read_text().encode("utf-16"))
    assert cli.main_init(["-C", str(wd), "-q", "--write"]) == 0
    raw = p.read_bytes()
    assert raw.startswith(b"\xff\xfe") and raw.decode("utf-16").count("\ufeff") == 0
    assert (wd / "estimator.ini.bak").read_bytes()[:2] == b"\xff\xfe"
    from navlab.estimator.init import sensor_values_for_init
    vals = sensor_values_for_init(wd)[0]
    ini = read_ini(p)                               # the values went into the UTF-16 file
    for key in ("Latitude_deg", "yaw_deg", "z"):
        assert float(ini[key]) == pytest.approx(vals[key], rel=1e-9), key
    assert len(ini.entries) == len(read_ini(wd / "estimator.ini.bak").entries)  # none appended


@pytest.mark.parametrize("prog", ["navlab-est", "navlab-init"])
def test_data_that_is_a_file_gives_one_line_and_exit_2(wd, capsys, prog):
    """A file named ``data`` where the data folder should be: one line naming it, exit 2 (not a
    NotADirectoryError traceback); the file is left as it was."""
    import shutil
    shutil.rmtree(wd / "data")
    (wd / "data").write_text("not a folder\n")
    main = {"navlab-est": cli.main_est, "navlab-init": cli.main_init}[prog]
    code, _, err = _run(main, wd, capsys)
    assert code == 2, err
    line = _one_error(err, prog)
    assert "data" in line and "not a folder" in line, line
    assert (wd / "data").read_text() == "not a folder\n"
