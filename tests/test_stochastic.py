"""navlab.core.stochastic: exact Markov discretisation, statistics of simulated processes, Van Loan, RMS."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from navlab.core import stochastic as sto


def test_markov_coefficients_exact():
    a, sd = sto.markov_coefficients(2.0, 10.0, 0.5)
    assert a == pytest.approx(np.exp(-0.05), rel=1e-15)
    assert sd == pytest.approx(2.0 * np.sqrt(1.0 - np.exp(-0.1)), rel=1e-14)
    assert sto.markov_coefficients(2.0, np.inf, 0.5) == (1.0, 0.0)  # random constant
    assert sto.markov_coefficients(2.0, 0.0, 0.5) == (0.0, 2.0)  # white noise
    # dt << T: std sqrt(2 dt / T) to full precision (no 1 - a^2 cancellation)
    a, sd = sto.markov_coefficients(1.0, 1.0, 1e-12)
    assert sd == pytest.approx(np.sqrt(2e-12), rel=1e-11)
    a, sd = sto.markov_coefficients([1.0, 3.0], [10.0, np.inf], 1.0)
    assert a.shape == (2,) and sd[1] == 0.0


def test_simulated_markov_statistics():
    std = np.array([0.5, 2.0, 1e-3])
    T = np.array([10.0, 3.0, 50.0])
    dt = 1.0
    n = 1_000_000
    x = sto.simulate_markov(std, T, dt, np.random.default_rng(5), n)
    assert x.shape == (n, 3)
    # effective number of independent samples >= n dt / (2 T) = 10^4 -> std error <= 0.7 %
    assert np.allclose(sto.rms(x), std, rtol=0.03)
    assert np.allclose(np.mean(x, axis=0) / std, 0.0, atol=0.05)
    for j in range(3):
        lag = int(T[j] / dt)
        rho = np.mean(x[lag:, j] * x[:-lag, j]) / np.mean(x[:, j] ** 2)
        assert rho == pytest.approx(np.exp(-1.0), abs=0.02)
        rho1 = np.mean(x[1:, j] * x[:-1, j]) / np.mean(x[:, j] ** 2)
        assert rho1 == pytest.approx(np.exp(-dt / T[j]), abs=0.01)


def test_random_constant_and_x0():
    x = sto.simulate_markov(np.full(4000, 3.0), np.inf, 0.1, np.random.default_rng(6), 50)
    assert np.all(x == x[0])
    assert np.std(x[0]) == pytest.approx(3.0, rel=0.05)
    y = sto.simulate_markov(1.0, 5.0, 0.1, np.random.default_rng(7), 10, x0=0.25)
    assert y.shape == (10,) and y[0] == 0.25
    assert sto.simulate_markov(1.0, 5.0, 0.1, np.random.default_rng(7), 0).shape == (0,)


def test_variable_dt():
    rng_dt = np.random.default_rng(8)
    n = 200_000
    dt = rng_dt.uniform(0.01, 3.0, n)
    std, T = 1.5, 4.0
    x = sto.simulate_markov(std, T, dt, np.random.default_rng(9), n)
    # standardised one-step innovations must be N(0, 1) and uncorrelated
    a, sd = sto.markov_coefficients(std, T, dt[1:])
    e = (x[1:] - a * x[:-1]) / sd
    assert np.std(e) == pytest.approx(1.0, rel=0.01)
    assert abs(np.mean(e[1:] * e[:-1])) < 0.01
    assert sto.rms(x) == pytest.approx(std, rel=0.03)
    # constant dt array == scalar dt (same random stream)
    xa = sto.simulate_markov(std, T, np.full(100, 0.2), np.random.default_rng(3), 100)
    xs = sto.simulate_markov(std, T, 0.2, np.random.default_rng(3), 100)
    assert np.array_equal(xa, xs)
    with pytest.raises(ValueError):
        sto.simulate_markov(std, T, dt[:10], np.random.default_rng(3), 100)


def test_simulate_markov_long_run():
    """An hour at 100 Hz (360,000 steps, three components): the compiled recursion gives the
    stationary std of each component (its speed: benchmarks/bench_stochastic.py)."""
    rng = np.random.default_rng(1)
    x = sto.simulate_markov([1.0, 2.0, 3.0], [10.0, 100.0, 1e3], 0.01, rng, 360_000)
    assert x.shape == (360_000, 3) and np.isfinite(x).all()
    assert sto.rms(x[:, 0]) == pytest.approx(1.0, rel=0.1)     # 3600 s / T = 360 correlation times


def test_van_loan_scalar_markov_exact():
    for std, T, dt in ((2.0, 10.0, 0.5), (1e-3, 300.0, 0.01), (5.0, 1.0, 3.0)):
        Phi, Qd = sto.van_loan(np.array([[-1.0 / T]]), np.array([[1.0]]),
                               np.array([[2.0 * std ** 2 / T]]), dt)
        a, sd = sto.markov_coefficients(std, T, dt)
        assert Phi[0, 0] == pytest.approx(a, rel=1e-12, abs=1e-12)
        assert Qd[0, 0] == pytest.approx(sd ** 2, rel=1e-12)


def test_van_loan_double_integrator_analytic():
    dt, q = 0.7, 0.3
    F = np.array([[0.0, 1.0], [0.0, 0.0]])
    G = np.array([[0.0], [1.0]])
    Phi, Qd = sto.van_loan(F, G, q, dt)
    assert np.allclose(Phi, [[1.0, dt], [0.0, 1.0]], rtol=0, atol=1e-15)
    ref = q * np.array([[dt ** 3 / 3, dt ** 2 / 2], [dt ** 2 / 2, dt]])
    assert np.allclose(Qd, ref, rtol=1e-13, atol=0)
    assert np.array_equal(Qd, Qd.T)


def test_rms():
    assert sto.rms([3.0, -4.0]) == pytest.approx(np.sqrt(12.5))
    x = np.array([[1.0, np.nan], [np.nan, np.nan], [-1.0, 2.0]])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        r0 = sto.rms(x, axis=0)
        r1 = sto.rms(x, axis=1)
    assert np.allclose(r0, [1.0, 2.0])
    assert r1[0] == 1.0 and np.isnan(r1[1]) and r1[2] == pytest.approx(np.sqrt(2.5))
    # RMS of a constant is the constant (guide Appendix B, note 2)
    assert sto.rms(np.full(10, -7.0)) == 7.0
