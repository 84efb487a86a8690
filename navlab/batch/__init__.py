"""navlab-batch: sensor trade studies and Monte Carlo over many simulated runs (docs/batch.md).

``study.py`` (study.ini: vary/link/window lines and the study's keys, cases), ``rundir.py`` (a
run's working directory), ``worker.py`` (one run: simulate, estimate, score, put in place),
``metrics.py`` (true errors, predicted std, NEES), ``execute.py`` (in-process, local pool, Dask),
``cluster.py`` (on a Dask worker: the version check and the warm-up), ``scratch.py`` (where runs
are built),
``tables.py`` (the CSV files), ``runner.py`` (:func:`run_study`), ``plot.py`` (figures).
"""
