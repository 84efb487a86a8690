"""A 24 h run of the Kalman filter and the smoother (issue 4): every posterior covariance P+ and
every smoothed covariance stays symmetric and positive definite.  Low-rate IMU (h_IMU = 0.1 s), every aiding sensor (posm every 5 s, depth,
DVL and compass at 1 Hz), KF at 1 Hz, the guide's trajectory (pitch oscillation) for 86,400 s."""

from __future__ import annotations

import shutil
import time
from pathlib import Path

import numpy as np
import pytest

from kf_helpers import example_workdir, set_key, sim_data

T_END = 86_400.0
TEMPLATE_TRAJRATE = Path(__file__).parents[1] / "navlab" / "templates" / "trajrate.py"


@pytest.mark.slow
def test_24_hours_covariance_stays_symmetric_positive_definite(tmp_path):
    from navlab.core.config import load_config
    from navlab.sensors.configs import CovMatrixConfig
    from navlab.estimator.covariance import make_cov_matrix
    from navlab.estimator.inputs import read_inputs
    from navlab.estimator.kalman import FilterOptions, run_filter
    from navlab.estimator.smoother import smooth
    from navlab.simulator.run import run_simulator
    wd = example_workdir(tmp_path / "wd")
    shutil.copy(TEMPLATE_TRAJRATE, wd / "trajrate.py")
    for key, value in (("sim_stoptime", T_END), ("skip_simulation_plot", 1),
                       ("save_sim_data_to_files", 0), ("random_seed", 424242)):
        set_key(wd / "Simulator.ini", key, value)
    for s, h in (("depthm", 1), ("cmps", 1)):
        set_key(wd / f"{s}_sim.ini", f"h_{s}", h)
    t0 = time.perf_counter()
    res = run_simulator(wd, quiet=True, plot=False)
    inp = read_inputs(wd, sim_data(res, wd / "data"))
    P0 = make_cov_matrix(inp.cfg, load_config(CovMatrixConfig, wd), inp.layout)
    t1 = time.perf_counter()
    fr = run_filter(inp, inp.nav0(), P0, FilterOptions(n_reset=5, keep_history=True))
    t2 = time.perf_counter()
    try:
        N = fr.schedule.t.size
        assert N >= 86_400 and fr.schedule.t[-1] == pytest.approx(T_END)
        figures = {"KF": _check_spd(fr.P_u)}
        Pl = np.asarray(fr.P_u[-1])
        # the std stays bounded (aided navigation): position < 10 m, yaw < 1 deg
        assert np.sqrt(Pl[0, 0]) < 10 and np.sqrt(Pl[1, 1]) < 10
        assert np.degrees(np.sqrt(Pl[8, 8])) < 1.0
        t3 = time.perf_counter()
        sm = smooth(fr, overwrite=True)
        t4 = time.perf_counter()
        figures["smooth"] = _check_spd(sm["P"])
        assert np.all(np.einsum("nii->ni", np.asarray(sm["P"][::997]))
                      <= np.einsum("nii->ni", np.asarray(fr.P_p[::997])) * (1 + 1e-9))
    finally:
        fr.close()
    print(f"24 h: simulator+inputs {t1 - t0:.1f} s, filter {t2 - t1:.1f} s, smoother "
          f"{t4 - t3:.1f} s, {N} KF steps; (max asymmetry, min eigenvalue of the correlation "
          f"matrices): {figures}")


def _check_spd(P_hist, chunk=2000):
    """Every matrix of the (N, n, n) history exactly symmetric and positive definite (the
    eigenvalues of its correlation matrix, scale-free, > 0).  Returns the worst figures."""
    worst_asym, min_eig = 0.0, np.inf
    for k0 in range(0, P_hist.shape[0], chunk):
        P = np.asarray(P_hist[k0:k0 + chunk])
        assert np.all(np.isfinite(P))
        worst_asym = max(worst_asym, float(np.max(np.abs(P - np.transpose(P, (0, 2, 1))))))
        d = np.sqrt(np.einsum("nii->ni", P))
        assert np.all(d > 0)
        min_eig = min(min_eig, float(np.linalg.eigvalsh(P / (d[:, :, None] * d[:, None, :])).min()))
    assert worst_asym == 0.0, worst_asym
    assert min_eig > 0.0, min_eig
    return worst_asym, min_eig
