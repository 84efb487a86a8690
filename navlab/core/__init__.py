"""The common core of navlab, below every part (simulator, estimator, preproc, export, plot).

Two kinds of modules, and nothing else:

* maths: :mod:`earth` (WGS-84, gravity, Earth and transport rate), :mod:`nvector` (n-vector and
  wander-azimuth frames), :mod:`rotation` (Euler angles, rotation vectors), :mod:`stochastic`
  (Markov discretisation, Van Loan, the guide's RMS "std"), :mod:`kernels` (compiled scalar
  kernels shared by the simulator and the estimator);
* working-directory files: :mod:`errors` (user errors with file, line and key), :mod:`ini` (legacy
  ini syntax), :mod:`config` (one dataclass per ini file), :mod:`datafiles` and :mod:`textcodec`
  (the Appendix D text files), :mod:`results` (the results store), :mod:`workdir` (where files
  live), :mod:`log` (run logs), :mod:`terminal` (is there a display, a person at a terminal).

The core imports numpy, scipy and numba only (never matplotlib, never a part); the import-linter
contracts in ``pyproject.toml`` enforce it.
"""
