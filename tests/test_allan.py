"""navlab-allan: the Allan-variance model (analytic), the noise fit on synthetic static records
(tolerances from the fit's claimed uncertainty, which comes from the Allan confidence intervals),
the command on a working directory (--write keeps every other byte), the errors."""

from __future__ import annotations

import math

import numpy as np
import pytest

from navlab.cli import main_allan
from navlab.core.errors import NavlabError
from navlab.core.ini import read_ini
from navlab.core.stochastic import simulate_markov
from navlab.preproc.allan import (AllanCurve, MARKOV_PEAK_RATIO, MARKOV_PEAK_X, allan_curve,
                                  fit_noise, markov_adev, model_adev)
from navlab.preproc.allan_run import ImuRecord, check_record, parse_axes
from navlab.sensors import files as sensor_files

H = 0.1                    # s: 10 Hz keeps the records cheap
GYRO = (5.8e-5, 2.6e-5, 20.0)        # N rad/sqrt(s), q rad/s, T s (MEMS, docs/noise-parameters)
ACC = (8.3e-4, 5.3e-4, 20.0)         # N m/s^(3/2), q m/s^2, T s


def _series(rng, n, N, q, T):
    return simulate_markov(q, T, H, rng, n) + rng.standard_normal(n) * N / math.sqrt(H)


def _static_rates(seed: int, hours: float):
    rng = np.random.default_rng(seed)
    n = int(hours * 3600 / H)
    omg = np.column_stack([_series(rng, n, *GYRO) for _ in range(3)])
    omg += np.array([3.6e-5, 0.0, -6.3e-5])               # earth rate at 60 deg N
    f = np.column_stack([_series(rng, n, *ACC) for _ in range(3)])
    f[:, 2] -= 9.82
    return omg, f


# ------------------------------------------------------------------------------------------------
def test_markov_adev_limits_are_analytic():
    q, T = 2.0, 50.0
    tau = np.array([1e-4, 1e-3]) * T                     # short: K^2 tau / 3, K^2 = 2 q^2 / T
    np.testing.assert_allclose(markov_adev(tau, q, T)**2, 2 * q**2 / T * tau / 3, rtol=1e-3)
    tau = np.array([1e3, 1e4]) * T                       # long: white noise of density 2 q^2 T
    np.testing.assert_allclose(markov_adev(tau, q, T)**2, 2 * q**2 * T / tau, rtol=2e-3)
    x = np.linspace(1.5, 2.3, 8001)                      # the maximum
    d = markov_adev(x * T, q, T)
    assert abs(x[np.argmax(d)] - MARKOV_PEAK_X) < 1e-3
    assert abs(d.max() / q - MARKOV_PEAK_RATIO) < 1e-4
    # both branches (Taylor below x = 0.01) against the direct formula in extended precision
    x = np.array([1e-3, 0.00999, 0.01001, 0.5], dtype=np.longdouble)
    ref = q * np.sqrt(2 * x - 3 + 4 * np.exp(-x) - np.exp(-2 * x)) / x
    np.testing.assert_allclose(markov_adev(x.astype(float) * T, q, T), ref.astype(float),
                               rtol=1e-8)


def test_fit_recovers_an_exact_model_curve():
    """A noise-free curve of white + Markov + RRW: the joint fit and the slope lines return the
    parameters (the fit machinery without sampling noise)."""
    tau = np.logspace(-1, 4.5, 60)
    N, q, T, K = 1e-4, 3e-5, 40.0, 1e-7
    d = model_adev(tau, N, q, T, K)
    c = AllanCurve(tau, d, d * 0.9, d / 0.9, np.full(60, 1e9), np.zeros(60, int),  # no log bias
                   np.full(60, 1000), 0.1, 4e5)
    f = fit_noise(c)
    assert f.N_fit == pytest.approx(N, rel=1e-4)
    assert f.q == pytest.approx(q, rel=1e-3) and f.T == pytest.approx(T, rel=1e-3)
    assert f.K_fit == pytest.approx(K, rel=1e-2)
    assert f.N == pytest.approx(N, rel=0.02)             # the -1/2 line through the short taus
    assert f.K == pytest.approx(K, rel=0.1)              # the +1/2 line at the longest taus
    assert f.B == pytest.approx(d.min() / 0.664, rel=1e-3) and not f.B_at_end
    # white + a dominant Markov bias: the floor is the Markov plateau, 0.6174 q = 0.664 B,
    # the datasheet conversion q = 1.0755 B of docs/noise-parameters.md
    d = model_adev(tau, 1e-5, 3e-5, 40.0)
    c = AllanCurve(tau, d, d * 0.9, d / 0.9, np.full(60, 1e9), np.zeros(60, int),
                   np.full(60, 1000), 0.1, 4e5)
    f = fit_noise(c)
    assert f.q / f.B == pytest.approx(1.0755, rel=0.03) and not f.B_at_end
    assert f.tau_B == pytest.approx(1.893 * 40.0, rel=0.5)


@pytest.mark.parametrize("seed", [3, 11])
def test_fit_recovers_simulated_white_and_markov_within_claimed_uncertainty(seed):
    """4 h at 10 Hz of white noise + a first-order Markov bias drawn by the core's exact
    discretisation: N, q and T within 3 claimed sigma (the claimed sigma is the fit's, from the
    confidence intervals of the Allan deviation; benchmarks/bench_allan.py measures its
    coverage)."""
    rng = np.random.default_rng(seed)
    n = int(4 * 3600 / H)
    for N, q, T in (GYRO, ACC):
        y = _series(rng, n, N, q, T)
        c = allan_curve(y, H)
        assert np.all(c.lo < c.adev) and np.all(c.adev < c.hi)
        f = fit_noise(c)
        r = f.rel_std
        assert r["N"] < 0.02 and r["q"] < 0.15 and r["T"] < 0.3      # informative bounds
        assert abs(math.log(f.N_fit / N)) < 3 * r["N"]
        assert abs(math.log(f.q / q)) < 3 * r["q"]
        assert abs(math.log(f.T / T)) < 3 * r["T"]
        assert f.N == pytest.approx(N, rel=0.03)
        assert f.notes == ()


def test_the_bound_has_the_analytic_limits_and_the_fit_does_not_beat_it():
    """The Cramer-Rao bound (preproc/allan_bound.py): a Markov bias alone gives ``T`` to
    ``sqrt(2 T / L)`` and ``q`` to ``sqrt(T / (2 L))`` (the variance of an AR(1) sample variance),
    white noise alone ``N`` to ``1 / sqrt(2 n)``; white noise on top only loosens the bound on
    ``T``, four times the record halves every bound; and the fit's own std on the record of
    the test above is not below the bound (an estimator claiming better would be wrong)."""
    from navlab.preproc.allan_bound import noise_model_bound
    L = 6 * 3600.0
    alone = noise_model_bound(1e-12, 1e-3, 20.0, 0.01, L)
    assert alone.T == pytest.approx(math.sqrt(2 * 20.0 / L), rel=0.01)
    assert alone.q == pytest.approx(math.sqrt(20.0 / (2 * L)), rel=0.01)
    white = noise_model_bound(1e-3, 0.0, 20.0, 0.01, 600.0)
    assert white.N == pytest.approx(1 / math.sqrt(2 * 60000)) and white.T == math.inf
    assert white.within(0.1) == 0.0 and alone.within(0.1) > 0.97
    Ts = [noise_model_bound(N, 1e-3, 20.0, 0.01, L).T for N in (1e-5, 1e-4, 1e-3, 3e-3)]
    assert Ts == sorted(Ts) and Ts[-1] > 2 * Ts[0]
    long = noise_model_bound(*GYRO, H, 4 * L)
    short = noise_model_bound(*GYRO, H, L)
    for name in ("N", "q", "T"):
        assert getattr(short, name) / getattr(long, name) == pytest.approx(2.0, rel=0.02)
    rng = np.random.default_rng(3)
    n = int(4 * 3600 / H)
    for N, q, T in (GYRO, ACC):
        f = fit_noise(allan_curve(_series(rng, n, N, q, T), H))
        b = noise_model_bound(f.N_fit, f.q, f.T, H, n * H)
        assert f.rel_std["T"] > 0.9 * b.T and f.rel_std["q"] > 0.9 * b.q
    with pytest.raises(ValueError):
        noise_model_bound(0.0, 1e-3, 20.0, 0.01, L)


# ------------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def static_workdir(tmp_path_factory):
    from navlab.templates import new_workdir
    wd = tmp_path_factory.mktemp("allan") / "wd"
    new_workdir("sim", wd)
    omg, f = _static_rates(5, 2.0)
    n = omg.shape[0] + 1
    tv = np.arange(n) * H
    first = np.zeros((1, 3))
    sensor_files.write_sensor(wd / "data", "IMU", tv,
                              sav_delta_theta_gyro_m=np.vstack([first, omg * H]),
                              sav_delta_v_acc_m=np.vstack([first, f * H]))
    return wd


@pytest.mark.slow
def test_command_prints_writes_and_keeps_the_rest_of_the_ini_files(static_workdir, tmp_path,
                                                                    capsys):
    wd = static_workdir
    before = {name: (wd / name).read_bytes() for name in ("estimator.ini", "IMU_sim.ini")}
    assert main_allan(["-C", str(wd), "--save", str(tmp_path / "figs"), "--write"]) == 0
    out = capsys.readouterr().out
    assert (tmp_path / "figs" / "allan_gyro.png").stat().st_size > 10_000
    assert (tmp_path / "figs" / "allan_acc.png").stat().st_size > 10_000
    printed = {}
    for line in out.splitlines():
        if "=" in line and not line.startswith("%"):
            key, rest = line.split("=", 1)
            printed[key.strip()] = float(rest.split("%")[0])
    assert len(printed) == 18
    assert out.count("Cramer-Rao bound of a record this long") == 6
    assert "pd_mn_gyro_x" in printed and "T_Df_acc_bias_z" in printed
    for name, old in before.items():
        path = wd / name
        assert (wd / (name + ".bak")).read_bytes() == old
        ini = read_ini(path)
        for key, v in printed.items():
            assert ini[key] == pytest.approx(v, rel=1e-12)
        new_lines = path.read_bytes().split(b"\n")
        old_lines = old.split(b"\n")
        assert len(new_lines) == len(old_lines)
        changed = [i for i, (a, b) in enumerate(zip(old_lines, new_lines)) if a != b]
        keys = {ini.entries[k].line - 1 for k in printed}
        assert set(changed) <= keys
        for i in changed:                 # only the value text differs
            assert old_lines[i].split(b"%")[1:] == new_lines[i].split(b"%")[1:]
    # the values are the simulated model's (2 h of 10 Hz: N to a few %, q and T coarser)
    for a in "xyz":
        assert printed[f"pd_mn_gyro_{a}"] == pytest.approx(GYRO[0], rel=0.03)
        assert printed[f"pd_mn_acc_{a}"] == pytest.approx(ACC[0], rel=0.03)
        assert printed[f"std_Domg_gyro_bias_{a}"] == pytest.approx(GYRO[1], rel=0.4)
        assert printed[f"T_Df_acc_bias_{a}"] == pytest.approx(ACC[2], rel=0.6)


def test_command_axes_subset(static_workdir, capsys):
    assert main_allan(["-C", str(static_workdir), "--axes", "gz,acc_x"]) == 0
    keys = [ln.split("=")[0].strip() for ln in capsys.readouterr().out.splitlines()
            if "=" in ln and not ln.startswith("%")]
    assert keys == ["pd_mn_gyro_z", "std_Domg_gyro_bias_z", "T_Domg_gyro_bias_z",
                    "pd_mn_acc_x", "std_Df_acc_bias_x", "T_Df_acc_bias_x"]


# ------------------------------------------------------------------------------------------------
def _rec(omg, f, h=H):
    return ImuRecord(h, omg, f, "test")


def test_record_too_short_and_not_static():
    omg, f = _static_rates(1, 0.02)                      # 72 s, 720 samples
    with pytest.raises(NavlabError, match="record too short"):
        check_record(_rec(omg, f))
    omg, f = _static_rates(2, 0.2)
    check_record(_rec(omg, f))
    omg[3000:3100, 2] += math.radians(5.0)               # a 10 s turn at 5 deg/s
    with pytest.raises(NavlabError, match="not static: the gyro_z 1-s mean at t = 30"):
        check_record(_rec(omg, f))
    omg, f = _static_rates(2, 0.2)
    f[5000:5200, 0] += 2.0                               # pushed
    with pytest.raises(NavlabError, match="not static: the acc_x"):
        check_record(_rec(omg, f))


def test_command_errors(tmp_path, capsys):
    empty = tmp_path / "empty"
    (empty / "data").mkdir(parents=True)
    assert main_allan(["-C", str(empty), "-q"]) == 2
    assert "IMU_tv.txt is missing" in capsys.readouterr().err
    assert main_allan(["-C", str(empty), "--imu-csv", str(tmp_path / "no.csv")]) == 2
    assert "IMU CSV file not found" in capsys.readouterr().err
    assert main_allan(["-C", str(empty), "--axes", "gyro_w"]) == 2
    assert "unknown axis 'gyro_w'" in capsys.readouterr().err


def test_write_needs_estimator_ini(tmp_path, capsys):
    omg, f = _static_rates(4, 0.05)
    t = np.arange(omg.shape[0]) * H
    path = tmp_path / "imu.csv"
    rows = np.column_stack([t, omg, f])
    path.write_text("t_gpst_unix_s,gyro_x_radps,gyro_y_radps,gyro_z_radps,acc_x_mps2,"
                    "acc_y_mps2,acc_z_mps2\n" + "\n".join(",".join(f"{v:.17g}" for v in r)
                                                       for r in rows) + "\n")
    assert main_allan(["-C", str(tmp_path), "--imu-csv", str(path), "--write", "-q"]) == 2
    assert "no estimator.ini" in capsys.readouterr().err
    assert main_allan(["-C", str(tmp_path), "--imu-csv", str(path), "--axes", "gyro",
                       "--save", str(tmp_path / "f")]) == 0
    assert (tmp_path / "f" / "allan_gyro.png").is_file()
    assert not (tmp_path / "f" / "allan_acc.png").exists()


def test_parse_axes():
    assert parse_axes(None) == ["gyro_x", "gyro_y", "gyro_z", "acc_x", "acc_y", "acc_z"]
    assert parse_axes("az gx") == ["gyro_x", "acc_z"]
    assert parse_axes("acc,GYRO_Y") == ["gyro_y", "acc_x", "acc_y", "acc_z"]


def test_set_ini_values_keeps_the_other_bytes_and_appends_missing_keys(tmp_path):
    from navlab.preproc.allan_run import set_ini_values
    path = tmp_path / "estimator.ini"
    old = (b"% head \xe9\r\npd_mn_gyro_x = 2.91e-05 ; % rad/sqrt(s): keep this\r\n"
           b"T_Domg_gyro_bias_x=600\r\n")
    path.write_bytes(old)
    backup = set_ini_values(path, {"pd_mn_gyro_x": 5.8e-5, "T_Domg_gyro_bias_x": 19.5,
                                   "std_Domg_gyro_bias_x": 2.6e-5})
    assert backup.read_bytes() == old
    assert path.read_bytes() == (b"% head \xe9\r\npd_mn_gyro_x = 5.8e-05 ; % rad/sqrt(s): keep "
                                 b"this\r\nT_Domg_gyro_bias_x=19.5\r\n"
                                 b"std_Domg_gyro_bias_x = 2.6e-05   % set by navlab-allan\r\n")
    assert read_ini(path)["std_Domg_gyro_bias_x"] == 2.6e-5


def test_navlab_sim_static_record_white_noise_convention(tmp_path):
    """navlab-sim's IMU noise keys and navlab-allan's ini lines mean the same thing: a 10-min
    static run at 10 Hz (white noise dominant) gives back pd_mn_gyro / pd_mn_acc within 3
    claimed sigma, and its simulated Markov bias std within a factor 2."""
    import re
    from navlab.preproc.allan_run import run_allan
    from navlab.simulator.run import run_simulator
    from navlab.templates import new_workdir
    wd = tmp_path / "wd"
    new_workdir("sim", wd)

    def put(name, values):
        text = (wd / name).read_text()
        for k, v in values.items():
            text, n = re.subn(rf"(?m)^({k}\s*=\s*)(\S+)", lambda m: m.group(1) + repr(v), text)
            assert n == 1
        (wd / name).write_text(text)
    put("simulator.ini", {"sim_stoptime": 600.0, "h": H, "posm_available": 0,
                          "depthm_available": 0, "DVL_available": 0, "cmps_available": 0,
                          "v_EB_B_x": 0.0, "skip_simulation_plot": 1})
    imu = {"h_IMU": H}
    for a in "xyz":
        imu.update({f"pd_mn_gyro_{a}": GYRO[0], f"std_Domg_gyro_bias_{a}": GYRO[1],
                    f"T_Domg_gyro_bias_{a}": 5.0, f"pd_mn_acc_{a}": ACC[0],
                    f"std_Df_acc_bias_{a}": ACC[1], f"T_Df_acc_bias_{a}": 5.0})
    put("IMU_sim.ini", imu)
    (wd / "trajrate.py").write_text("def trajrate(t, h):\n    return (0, 0, 0), (0, 0, 0)\n")
    run_simulator(wd, quiet=True, plot=False)
    res = run_allan(wd, show=False)
    assert res.figures == []
    for a in res.axes:
        N, q = (GYRO if a.group == "gyro" else ACC)[:2]
        assert abs(math.log(a.fit.N_fit / N)) < 3 * a.fit.rel_std["N"] < 0.1, a.name
        assert 0.5 < a.fit.q / q < 2.0, a.name
