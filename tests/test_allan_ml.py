"""navlab-allan's maximum-likelihood fit (navlab.preproc.allan_ml): the block-averaged spectrum
against a brute-force autocovariance sum, its derivatives against finite differences, its
information against allan_bound's (independent code), the fit on simulated records against its
own claimed std and the bound over many seeds, the spectrum test on records the model does not
fit (flicker, random walk, white noise alone), damaged input, and the command's ini lines saying
which estimate they took."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from scipy.stats import chi2

from navlab.cli import main_allan
from navlab.core.errors import NavlabError
from navlab.core.stochastic import simulate_markov
from navlab.preproc.allan_bound import noise_model_bound
from navlab.preproc.allan_ml import (P_MISFIT, block_fisher, block_spectrum, fit_ml,
                                     periodogram)

H = 0.1                               # s: 10 Hz keeps the records cheap
GYRO = (5.8e-5, 2.6e-5, 20.0)         # N rad/sqrt(s), q rad/s, T s (MEMS, docs/noise-parameters)
N_2H = int(2 * 3600 / H)              # 2 h: 360 time constants


def _series(rng, n, N, q, T, h=H):
    return simulate_markov(q, T, h, rng, n) + rng.standard_normal(n) * N / math.sqrt(h)


def _flicker(rng, n, std):
    """1/f noise: white Fourier coefficients shaped by f^(-1/2)."""
    f = np.arange(n // 2 + 1, dtype=float)
    f[0] = 1.0
    x = np.fft.irfft((rng.standard_normal(f.size) + 1j * rng.standard_normal(f.size))
                     / np.sqrt(f), n)
    return x / x.std() * std


def _brute_spectrum(N, q, T, h, m, w, lags=4000):
    """Spectrum of m-sample block averages from their autocovariance, summed sample pair by
    sample pair: ``cov(z_0, z_l) = sum_{i,k} q^2 a^|l m + k - i| / m^2`` (+ white at lag 0)."""
    a = math.exp(-h / T)
    i = np.arange(m)
    gam = np.array([np.sum(a ** np.abs(l * m + i[:, None] - i[None, :])) for l in range(lags)])
    gam *= q * q / (m * m)
    gam[0] += N * N / (m * h)
    return gam[0] + 2.0 * np.cos(np.outer(w, np.arange(1, lags))) @ gam[1:]


@given(st.integers(1, 6), st.floats(0.3, 30.0), st.floats(0.0, 3.0))
@settings(max_examples=25, deadline=None)
def test_block_spectrum_is_the_autocovariance_sum(m, T_over_h, white):
    h, q = 0.1, 1.3
    T = T_over_h * h * m
    w = np.linspace(0.01, np.pi, 7)
    S = block_spectrum(white, q, T, h, m, 1.0 - np.cos(w))
    np.testing.assert_allclose(S, _brute_spectrum(white, q, T, h, m, w), rtol=1e-9)
    assert np.all(S > 0)


def test_block_spectrum_limits_and_derivatives():
    h, m = 0.01, 1
    w = np.array([1e-6, 1e-3, 0.1, 1.0, np.pi])
    v = 2.0 * np.sin(w / 2) ** 2
    N, q, T = 2e-4, 3e-5, 40.0
    a = math.exp(-h / T)
    ref = N * N / h + q * q * (1 - a * a) / (1 - 2 * a * np.cos(w) + a * a)   # allan_bound's
    np.testing.assert_allclose(block_spectrum(N, q, T, h, m, v), ref, rtol=1e-9)
    # white noise only: flat N^2 / H for any block length
    for mm in (1, 5):
        np.testing.assert_allclose(block_spectrum(N, 0.0, T, h, mm, v), N * N / (mm * h))
    # T far beyond the record: the Markov part is a random walk at these frequencies, power
    # (2 q^2 / T) h^2 / (2 (1 - cos w)) (rate random walk K^2 = 2 q^2 / T), without cancellation
    Tl = 1e9
    np.testing.assert_allclose(block_spectrum(0.0, q, Tl, h, 1, v[:3]),
                               2 * q * q / Tl * h / (2 * v[:3]), rtol=1e-3)
    for mm in (1, 3):                       # the Markov part alone (N = 0 for q and T: the
        for i in range(3):                  # white level would swamp the differences)
            p = np.log([N if i == 0 else 1e-300, q, T])
            _, dS = block_spectrum(*np.exp(p), h, mm, v, derivs=True)
            d = 1e-6
            hi, lo = p.copy(), p.copy()
            hi[i] += d
            lo[i] -= d
            fd = (block_spectrum(*np.exp(hi), h, mm, v) - block_spectrum(*np.exp(lo), h, mm, v)
                  ) / (2 * d)
            np.testing.assert_allclose(dS[i], fd, rtol=1e-6)


def test_information_is_allan_bounds_and_block_averaging_costs_only_N():
    """block_fisher (complex-step derivatives of the block spectrum) against allan_bound's own
    analytic derivatives (m = 1), and what averaging 4 samples costs: T and q keep their bound
    (the Markov power is far below the block rate), N's std grows by about sqrt(4)."""
    N, q, T = GYRO
    n = 200_001                       # odd: both sum the same Fourier frequencies (no Nyquist)
    full = noise_model_bound(N, q, T, H, n * H)
    rel = np.sqrt(np.diag(np.linalg.inv(block_fisher(N, q, T, H, 1, n))))
    np.testing.assert_allclose(rel, [full.N, full.q, full.T], rtol=1e-6)
    rel4 = np.sqrt(np.diag(np.linalg.inv(block_fisher(N, q, T, H, 4, n // 4))))
    assert rel4[1] / full.q == pytest.approx(1.0, abs=0.02)
    assert rel4[2] / full.T == pytest.approx(1.0, abs=0.02)
    assert 1.5 < rel4[0] / full.N < 2.1


def test_ml_fit_of_a_markov_bias_alone_has_the_analytic_bound():
    """White noise far below the bias: the claimed stds are the classical sqrt(2 T / L) for T
    and sqrt(T / (2 L)) for q, the estimates within them, and the unresolved white noise is a
    note, not a reason to drop the estimate."""
    q, T = GYRO[1], GYRO[2]
    L = N_2H * H
    for seed in (2, 3):
        rng = np.random.default_rng(seed)
        f = fit_ml(simulate_markov(q, T, H, rng, N_2H) + rng.standard_normal(N_2H) * 1e-4 * q, H)
        assert f.rel_std["T"] == pytest.approx(math.sqrt(2 * T / L), rel=0.1)
        assert f.rel_std["q"] == pytest.approx(math.sqrt(T / (2 * L)), rel=0.1)
        assert abs(math.log(f.T / T)) < 3.5 * f.rel_std["T"]
        assert abs(math.log(f.q / q)) < 3.5 * f.rel_std["q"]
        assert f.fits
    assert any("white noise not resolved" in n for n in f.notes)


@pytest.mark.slow
def test_ml_fit_is_unbiased_at_the_bound_and_its_std_is_honest():
    """30 records of 2 h at 10 Hz (white + the core's exact Markov draws, T = 20 s): the errors
    divided by the fit's claimed std are standard normal (sum of squares in the chi-square
    99.9 % interval, about 68 % within one std), the spread over seeds is the Cramer-Rao bound's
    (chi-square interval of a std), and the spectrum test rejects at the nominal rate."""
    rng = np.random.default_rng(20)
    k = 30
    z, err, p = [], [], []
    for _ in range(k):
        f = fit_ml(_series(rng, N_2H, *GYRO), H)
        e = np.log([f.N, f.q, f.T]) - np.log(GYRO)
        err.append(e)
        z.append(e / np.array([f.rel_std[x] for x in "NqT"]))
        p.append(f.p_fit)
    z, err, p = np.array(z), np.array(err), np.array(p)
    lo, hi = chi2.ppf([5e-4, 1 - 5e-4], k)
    for j in range(3):
        assert lo < np.sum(z[:, j] ** 2) < hi, (j, np.sum(z[:, j] ** 2))
        assert 0.4 < np.mean(np.abs(z[:, j]) < 1.0) < 0.93
        assert abs(np.mean(z[:, j])) < 3.3 / math.sqrt(k)            # no bias beyond 3.3 se
    bound = noise_model_bound(*GYRO, H, N_2H * H)
    lo, hi = np.sqrt(chi2.ppf([5e-4, 1 - 5e-4], k - 1) / (k - 1))
    for j, x in enumerate("NqT"):
        ratio = np.std(err[:, j], ddof=1) / getattr(bound, x)
        assert lo < ratio < hi, (x, ratio)
    assert np.sum(p < 0.05) <= 6 and np.sum(p < P_MISFIT) <= 1        # binomial(30, 0.05)


def test_ml_fit_on_block_averages_keeps_the_markov_information():
    rng = np.random.default_rng(5)
    y = _series(rng, N_2H, *GYRO)
    full = fit_ml(y, H)
    f = fit_ml(y, H, max_samples=N_2H // 4)
    assert (f.m, f.H, f.n) == (4, 4 * H, N_2H // 4) and full.m == 1
    assert f.fits and full.fits
    assert f.rel_std["T"] / full.rel_std["T"] == pytest.approx(1.0, abs=0.05)
    for x, v in zip("NqT", GYRO):
        assert abs(math.log(getattr(f, x) / v)) < 3.5 * f.rel_std[x]
        assert abs(math.log(getattr(f, x) / getattr(full, x))) < 0.5 * f.rel_std[x]


def test_records_the_model_does_not_fit_are_called_so():
    """Flicker: the spectrum test fails (p < 1e-3) and says so; a rate random walk: T goes
    beyond the record (a random walk, not a Markov bias); white noise alone: no Markov bias to
    determine.  None of them is used for the ini lines."""
    rng = np.random.default_rng(7)
    w = rng.standard_normal(N_2H) * GYRO[0] / math.sqrt(H)
    flick = fit_ml(w + _flicker(rng, N_2H, 3e-5), H)
    assert not flick.fits and flick.p_fit < P_MISFIT
    assert "does not fit this record's spectrum" in flick.notes[0]
    rw = fit_ml(w + np.cumsum(rng.standard_normal(N_2H)) * 1e-6 * math.sqrt(H), H)
    assert not rw.fits and any("random walk" in n for n in rw.notes)
    white = fit_ml(w, H)
    assert not white.fits and white.notes


def test_damaged_input_is_a_clear_error():
    rng = np.random.default_rng(1)
    y = _series(rng, 5000, *GYRO)
    with pytest.raises(NavlabError, match="at least 64"):
        fit_ml(y[:50], H)
    y[100] = np.nan
    with pytest.raises(NavlabError, match="finite"):
        fit_ml(y, H)
    with pytest.raises(NavlabError, match="no noise"):
        fit_ml(np.full(5000, 3.0), H)
    I, v, m, n = periodogram(np.arange(1000.0), H, max_samples=300)
    assert (m, n, I.size) == (4, 250, 124) and np.all(v > 0)


@pytest.mark.slow
def test_command_ini_lines_say_which_estimate_they_took(tmp_path, capsys):
    """An IMU CSV whose gyro_x is white + flicker and gyro_y white + Markov: gyro_y's lines are
    the ML estimate (labelled ML), gyro_x's the Allan fit's (labelled so, the report saying the
    ML model does not fit); --write appends the keys estimator.ini lacks, saying so."""
    rng = np.random.default_rng(11)
    n = N_2H
    omg = np.column_stack([rng.standard_normal(n) * GYRO[0] / math.sqrt(H)
                           + _flicker(rng, n, 3e-5), _series(rng, n, *GYRO),
                           _series(rng, n, *GYRO)])
    f = np.column_stack([_series(rng, n, 8.3e-4, 5.3e-4, 20.0) for _ in range(3)])
    t = np.arange(n) * H
    path = tmp_path / "imu.csv"
    np.savetxt(path, np.column_stack([t, omg, f]), delimiter=",", fmt="%.10g",
               header="t_gpst_unix_s,gyro_x_radps,gyro_y_radps,gyro_z_radps,acc_x_mps2,"
                      "acc_y_mps2,acc_z_mps2", comments="")
    (tmp_path / "estimator.ini").write_text("% an estimator.ini without the IMU keys\n")
    assert main_allan(["-C", str(tmp_path), "--imu-csv", str(path), "--axes", "gx,gy",
                       "--write"]) == 0
    out = capsys.readouterr().out
    written = (tmp_path / "estimator.ini").read_text()
    assert written.count("set by navlab-allan, ML estimate (Allan fit: gyro_x)") == 6
    lines = {ln.split("=")[0].strip(): ln for ln in out.splitlines()
             if "=" in ln and not ln.startswith("%")}
    assert lines["pd_mn_gyro_x"].endswith("; Allan fit")
    assert lines["T_Domg_gyro_bias_x"].endswith("; Allan fit")
    assert lines["T_Domg_gyro_bias_y"].endswith("; ML")
    assert "DOES NOT FIT" in out and "ini lines of gyro_x: the Allan fit (the ML model" in out
    assert "ini lines of gyro_y: the ML estimate" in out
    T_y = float(lines["T_Domg_gyro_bias_y"].split("=")[1].split("%")[0])
    ml = fit_ml(omg[:, 1], H)
    assert T_y == pytest.approx(ml.T, rel=1e-3)
    assert abs(math.log(T_y / GYRO[2])) < 3.5 * ml.rel_std["T"]
