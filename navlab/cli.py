"""Command-line entry points: parse arguments, call one library function, map user errors to exit 2.

Each ``main_*`` function is a console script (see ``pyproject.toml``). They are thin on purpose: all
behaviour lives in the library functions named in ``docs/architecture.md`` so that scripts and tests call
the same code. A :class:`navlab.core.errors.NavlabError` (a user error: bad ini value, missing file) prints one
line ``navlab-xxx: error: file:line: key: message`` and exits with code 2; ``--debug`` shows the full
traceback instead. Subpackages are imported only when their command runs, so ``--help`` is instant.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import sys
import warnings
from pathlib import Path
from typing import Callable, Sequence

EXIT_USER_ERROR = 2
EXIT_INTERRUPTED = 130


def _argument_parser(**kwargs) -> argparse.ArgumentParser:
    """An ``argparse`` parser with ``--version`` (every command has it)."""
    from navlab import __version__
    p = argparse.ArgumentParser(**kwargs)
    p.add_argument("--version", action="version", version=f"%(prog)s (navlab) {__version__}")
    return p


def _parser(prog: str, description: str, *, plot_option: bool = True) -> argparse.ArgumentParser:
    p = _argument_parser(prog=prog, description=description)
    p.add_argument("-C", "--workdir", default=".", metavar="DIR",
                   help="working directory (default: the current directory)")
    if plot_option:
        p.add_argument("--no-plot", action="store_true",
                       help="open no plot window (the plot menu at the end; navlab-preproc's figure windows)")
    p.add_argument("-q", "--quiet", action="store_true", help="print only warnings and errors")
    p.add_argument("--debug", action="store_true", help="show full tracebacks for user errors")
    return p


def _plot_flag(args) -> bool | None:
    """``False`` when --no-plot was given, else ``None`` (let the ini file decide)."""
    return False if getattr(args, "no_plot", False) else None


def _load(module: str, name: str) -> Callable:
    """Import ``module`` and return its attribute ``name`` (only when the command runs)."""
    from navlab.core.errors import ConfigError
    try:
        mod = importlib.import_module(module)
    except ModuleNotFoundError as exc:
        if exc.name is not None and exc.name.startswith("navlab"):
            raise ConfigError(f"this navlab installation has no {module} "
                              f"(the capability is not implemented yet)") from exc
        raise
    return getattr(mod, name)


def _show_warning(message, category, filename, lineno, file=None, line=None):
    from navlab.core.errors import NavlabWarning
    from navlab.core.log import format_warning
    stream = sys.stderr if file is None else file
    if issubclass(category, NavlabWarning):
        print(format_warning(message), file=stream)
    else:
        print(warnings.formatwarning(message, category, filename, lineno, line), end="", file=stream)


def _late_sigint(prog: str) -> None:
    """After the command's work: a Ctrl-C that arrives while the process ends (interpreter
    shutdown, threads joining) exits cleanly with 130 and says so, instead of a traceback or a
    death by SIGINT (exit -2)."""
    import os
    import signal

    def handler(signum, frame):
        with contextlib.suppress(Exception):
            sys.stdout.flush()
            print(f"{prog}: interrupted", file=sys.stderr, flush=True)
        os._exit(EXIT_INTERRUPTED)
    with contextlib.suppress(ValueError, OSError):      # not the main thread: leave it
        signal.signal(signal.SIGINT, handler)


def _say_compiling(args) -> Callable[[str], None]:
    """The printer of the one compile notice: stderr; in quiet mode only to a terminal."""
    def say(line: str) -> None:
        if not getattr(args, "quiet", False) or sys.stderr.isatty():
            print(line, file=sys.stderr, flush=True)
    return say


def _compile_notice(prog: str, args) -> None:
    """Say once, on stderr, that the command is about to compile numba's kernels (a cold cache,
    navlab.warmup.compile_notice); nothing when they are in the cache."""
    if prog == "navlab-demo":
        return                              # main_demo warms up itself
    if getattr(args, "scheduler", None):
        return                              # the cluster's workers compile, not this client
    wd = getattr(args, "workdir", None)
    if wd is not None and not Path(wd).is_dir():
        return                              # the command stops at once with its error
    try:
        from navlab.warmup import COMMAND_TASKS, compile_notice
        line = compile_notice(prog) if prog in COMMAND_TASKS else None
    except Exception:                       # a hint only: never in the way of the command
        return
    if line:
        _say_compiling(args)(line)


def _run(prog: str, args, action: Callable[[], object], console: bool = False) -> int:
    """Run ``action`` turning user errors, and the machine's refusals (a full disk, a folder that
    may not be written: navlab.core.space.plain_os_error), into one line and exit code 2.
    ``console``: called as a console script (no argv given): a late Ctrl-C exits 130."""
    from navlab.core.errors import NavlabError
    try:
        try:
            with warnings.catch_warnings():     # restores warnings.showwarning afterwards
                warnings.showwarning = _show_warning
                with _workdir_sensors(args):
                    _compile_notice(prog, args)
                    action()
        except OSError as exc:
            from navlab.core.space import plain_os_error
            err = plain_os_error(exc)
            if err is None:
                raise
            raise err from exc
    except NavlabError as err:
        if args.debug:
            raise
        print(f"{prog}: error: {err}", file=sys.stderr)
        return EXIT_USER_ERROR
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    finally:
        if console:
            _late_sigint(prog)
    return 0


def _workdir_sensors(args):
    """The further sensors the command's working directory declares in its sensors.ini
    (:func:`navlab.sensors.instances.workdir_sensors`), registered for the run: the directory
    of ``-C``, of navlab-new's / navlab-demo's ``directory`` (when it exists), or the folder of
    navlab-batch's study file."""
    import contextlib
    wd = getattr(args, "workdir", None) or getattr(args, "directory", None)
    if wd is None and getattr(args, "study", None):
        wd = Path(args.study).parent
    if wd is None or not Path(wd).is_dir():
        return contextlib.nullcontext(())
    return _load("navlab.sensors.instances", "workdir_sensors")(wd)


def _workdir(args) -> Path:
    from navlab.core.errors import ConfigError
    wd = Path(args.workdir)
    if not wd.is_dir():
        raise ConfigError(f"working directory {wd} does not exist", key="-C/--workdir")
    return wd


# ----------------------------------------------------------------------------------------------
def main_sim(argv: Sequence[str] | None = None) -> int:
    """``navlab-sim``: simulate the trajectory and the sensors of a working directory."""
    p = _parser("navlab-sim", "Simulate a trajectory and its sensors (guide 2.2, 2.3, 3.5): reads "
                "simulator.ini, <sensor>_sim.ini and trajrate.py or Trajrate.m, writes data/.")
    p.add_argument("--raw-logs", metavar="DIR",
                   help="also write the simulation as raw sensor logs into DIR (for preproc)")
    args = p.parse_args(argv)

    def action():
        wd = _workdir(args)
        run = _load("navlab.simulator.run", "run_simulator")
        run(wd, quiet=args.quiet, plot=_plot_flag(args), raw_logs=args.raw_logs)
    return _run(p.prog, args, action, console=argv is None)


def main_est(argv: Sequence[str] | None = None) -> int:
    """``navlab-est``: navigation equations, Kalman filter and smoother on the data in data/."""
    p = _parser("navlab-est", "Estimate position, attitude and velocity (guide 2.4, 2.5, 3.6): "
                "navigation equations, error-state Kalman filter and RTS smoother on data/.")
    p.add_argument("--adaptive-R", metavar="SENSORS",
                   help="comma-separated aiding sensors (e.g. DVL): run twice, the second time "
                        "with each one's R per measurement from the first run's innovations "
                        "(its _est_quality.txt; an existing one kept as .bak; docs/consistency.md)")
    p.add_argument("--adaptive-window", type=float, default=10.0, metavar="S",
                   help="with --adaptive-R: half the averaging window [s] (default 10)")
    args = p.parse_args(argv)

    def action():
        wd = _workdir(args)
        if args.adaptive_R:
            run = _load("navlab.estimator.adaptive", "run_adaptive")
            _, text = run(wd, [n.strip() for n in args.adaptive_R.split(",") if n.strip()],
                          args.adaptive_window, quiet=args.quiet, plot=_plot_flag(args))
            if not args.quiet:
                print(text)
            return
        run = _load("navlab.estimator.run", "run_estimator")
        run(wd, quiet=args.quiet, plot=_plot_flag(args))
    return _run(p.prog, args, action, console=argv is None)


def main_preproc(argv: Sequence[str] | None = None) -> int:
    """``navlab-preproc``: real sensor logs to estimator input (guide C.1)."""
    p = _parser("navlab-preproc", "Preprocess real sensor logs into the estimator's data files "
                "(guide C.1): merge, select interval, remove wild points, compensate lever arms.")
    p.add_argument("--batch", action="store_true",
                   help="never ask: use the automation values of preproc.ini or the defaults")
    p.add_argument("--import", dest="import_format", choices=("rtklib", "csv"),
                   metavar="FORMAT",
                   help="rtklib: a CSV IMU log and an RTKLIB .pos solution (--imu, --pos; plain "
                        "or .gz files; docs/real-data.md); csv: the sensor CSV logs of "
                        "preproc.ini's csv_* column map (docs/preproc.md), instead of HUGIN's "
                        "sequential logs")
    p.add_argument("--imu", metavar="FILE",
                   help="with --import rtklib: IMU log (SI CSV with header, or raw CSV + "
                        "FILE.tag)")
    p.add_argument("--pos", metavar="FILE",
                   help="with --import rtklib: RTKLIB .pos solution (GPST)")
    p.add_argument("--tag", metavar="FILE",
                   help="with --import rtklib: RTKLIB .tag of a raw IMU CSV (default: FILE.tag, "
                        "with or without .gz)")
    p.add_argument("--scan-lag", nargs=3, type=float, metavar=("FROM", "TO", "STEP"),
                   help="with --import: import and estimate once per IMU time lag FROM..TO [s] "
                        "in scratch copies and report the lag with the smallest posm "
                        "innovations (imu_lag_scan.txt); data/ is not changed")
    args = p.parse_args(argv)

    def action():
        from navlab.core.terminal import is_interactive
        wd = _workdir(args)
        if args.scan_lag is not None:
            from navlab.core.errors import NavlabError
            if args.import_format is None:
                raise NavlabError("--scan-lag needs --import rtklib or --import csv")
            lag = _load("navlab.lagscan", "lag_grid")
            scan = _load("navlab.lagscan", "scan_imu_lag")
            scan(wd, lag(*args.scan_lag), import_format=args.import_format,
                 imu_file=args.imu, pos_file=args.pos, tag_file=args.tag, quiet=args.quiet)
            return
        run = _load("navlab.preproc.run", "run_preproc")
        run(wd, batch=args.batch or not is_interactive(), quiet=args.quiet,
            import_format=args.import_format, imu_file=args.imu, pos_file=args.pos,
            tag_file=args.tag, plot=_plot_flag(args))
    return _run(p.prog, args, action, console=argv is None)


def main_export(argv: Sequence[str] | None = None) -> int:
    """``navlab-export``: write the estimated trajectory in the guide's and other formats."""
    p = _parser("navlab-export", "Export the smoothed (or real-time) result (guide D.1).",
                plot_option=False)
    p.add_argument("--format", nargs="+", default=["txt"], metavar="NAME",
                   help="one or more formats (default: txt = the guide's D.1 files)")
    p.add_argument("--realtime", action="store_true",
                   help="export the Kalman filter (or naveq) solution instead of the smoother")
    p.add_argument("--interval", nargs=2, type=float, metavar=("T0", "T1"),
                   help="export only this interval (s after start_time)")
    p.add_argument("--every", type=float, metavar="S",
                   help="decimate track formats to one point every S seconds")
    p.add_argument("--stale", action="store_true",
                   help="export results computed from other data than data/ holds now "
                        "(refused otherwise; docs/guarantees.md)")
    p.add_argument("--time-system", choices=("utc", "gpst"), default="utc",
                   help="what data/start_time.txt counts: utc = UNIX time (default), gpst = GPST "
                        "calendar seconds (RTKLIB, rtk-drive)")
    args = p.parse_args(argv)

    def action():
        wd = _workdir(args)
        run = _load("navlab.export.run", "run_export")
        written = run(wd, formats=tuple(args.format), realtime=args.realtime,
                      interval=None if args.interval is None else tuple(args.interval),
                      every=args.every, time_system=args.time_system,
                      progress=not args.quiet, stale=args.stale)
        if not args.quiet:
            for path in written:
                print(f"wrote {path}")
    return _run(p.prog, args, action, console=argv is None)


def main_plot(argv: Sequence[str] | None = None) -> int:
    """``navlab-plot``: the plot menu (guide plot_general)."""
    p = _parser("navlab-plot", "Plot menu for the results in a working directory (guide 2.6, 5.4).",
                plot_option=False)
    p.add_argument("--select", nargs="+", type=int, action="append", default=[], metavar="N",
                   help="press these menu buttons in turn and show that figure (may be repeated)")
    p.add_argument("--save", metavar="DIR", help="save the selected figures into DIR, headless")
    p.add_argument("--all", action="store_true", help="with --save: every figure that has data")
    p.add_argument("--format", default="png", choices=("png", "pdf", "svg"),
                   help="file format for --save (default png)")
    p.add_argument("--text", action="store_true", help="menu in the terminal instead of a window")
    p.add_argument("-j", "--jobs", type=int, metavar="N",
                   help="with --save: draw N figures at a time in worker processes (default: one "
                        "per core within a memory budget, docs/figures.md; 1: one after the other)")
    p.add_argument("--exported", action="store_true",
                   help="plot the exported files found in the working directory")
    p.add_argument("--compare", metavar="OTHER_DIR", help="with --exported: plot the difference")
    p.add_argument("--stale", action="store_true",
                   help="plot estimator results computed from other data than data/ holds now "
                        "(refused otherwise; docs/guarantees.md)")
    args = p.parse_args(argv)

    def action():
        wd = _workdir(args)
        if args.exported or args.compare is not None:
            run = _load("navlab.export.plot_exported", "plot_exported")
            written = run(wd, compare=args.compare, save=args.save, fmt=args.format)
        else:
            run = _load("navlab.plot.menu", "run_plot")
            written = run(wd, select=[list(s) for s in args.select], save=args.save,
                          all_figures=args.all, text=args.text, fmt=args.format,
                          progress=not args.quiet, jobs=args.jobs, stale=args.stale)
        if not args.quiet:
            for path in written or ():
                print(f"wrote {path}")
    return _run(p.prog, args, action, console=argv is None)


def main_cov(argv: Sequence[str] | None = None) -> int:
    """``navlab-cov``: make_and_save_cov_matrix: cov_matrix.ini + estimator.ini -> initial_P_KF_u.txt."""
    p = _parser("navlab-cov", "Make the initial Kalman filter covariance matrix initial_P_KF_u.txt "
                "from cov_matrix.ini and estimator.ini (the guide's make_and_save_cov_matrix).",
                plot_option=False)
    args = p.parse_args(argv)

    def action():
        wd = _workdir(args)
        make = _load("navlab.estimator.covariance", "make_and_save_cov_matrix")
        path = make(wd)
        if not args.quiet:
            print(f"wrote {path}")
    return _run(p.prog, args, action, console=argv is None)


def main_init(argv: Sequence[str] | None = None) -> int:
    """``navlab-init``: get_sensor_values_for_init: initial values for estimator.ini from the sensors."""
    p = _parser("navlab-init", "Interpolate position, depth, attitude and velocity from the sensor "
                "data at the estimation start time, in estimator.ini syntax (the guide's "
                "get_sensor_values_for_init).", plot_option=False)
    p.add_argument("--time", type=float, metavar="T",
                   help="initialisation time, s after start_time (default: the estimator's start)")
    p.add_argument("--write", action="store_true",
                   help="put the values into estimator.ini (keeps estimator.ini.bak)")
    p.add_argument("--gyrocompass-max-std", type=float, default=10.0, metavar="DEG",
                   help="take no IMU heading (gyrocompass / alignment) when its expected std is "
                        "larger (default 10 deg)")
    p.add_argument("--align-method", choices=("inertial", "body"), default="inertial",
                   help="heading from the IMU: 'inertial' (inertial-frame coarse alignment, "
                        "static or swaying base; default) or 'body' (body-frame averaging, "
                        "static only)")
    p.add_argument("--align-window", type=float, metavar="S",
                   help="longest alignment interval from t, s (default: a static interval to "
                        "its end, a swaying one 600 s)")
    args = p.parse_args(argv)

    def action():
        wd = _workdir(args)
        get = _load("navlab.estimator.init", "get_sensor_values_for_init")
        text = get(wd, t=args.time, write=args.write,
                   max_gyrocompass_std_deg=args.gyrocompass_max_std,
                   align_method=args.align_method, align_window_s=args.align_window)
        if not args.quiet:
            print(text)
    return _run(p.prog, args, action, console=argv is None)


def main_tune(argv: Sequence[str] | None = None) -> int:
    """``navlab-tune KEY ...``: maximum-likelihood noise parameters from the run's innovations."""
    p = _parser("navlab-tune", "Estimate the named estimator.ini noise parameters (stds, power "
                "densities, time constants; an axis triple by its common name, e.g. pd_mn_gyro) "
                "by maximum likelihood from the Kalman filter's innovations, with 95 % "
                "intervals (docs/tuning.md).", plot_option=False)
    p.add_argument("keys", nargs="+", metavar="KEY", help="estimator.ini key or axis-triple name")
    p.add_argument("--max-evals", type=int, default=100, metavar="N",
                   help="filter passes of the search at most (default 100; the intervals take "
                        "2 p^2 + 1 more for p parameters)")
    p.add_argument("--window", type=float, nargs=2, metavar=("T0", "T1"),
                   help="use only the measurements between T0 and T1 s")
    p.add_argument("--gate", choices=("freeze", "off"), default="freeze",
                   help="innovation gate while tuning: freeze the first pass's rejections "
                        "(default) or off")
    p.add_argument("--write", action="store_true",
                   help="put the estimates into estimator.ini (keeps estimator.ini.bak)")
    args = p.parse_args(argv)

    def action():
        wd = _workdir(args)
        run = _load("navlab.estimator.tune", "run_tune")
        _, text = run(wd, args.keys, max_evals=args.max_evals, window=args.window,
                      gate=args.gate, write=args.write, quiet=args.quiet)
        if not args.quiet:
            print(text)
    return _run(p.prog, args, action, console=argv is None)


def main_new(argv: Sequence[str] | None = None) -> int:
    """``navlab-new sim|real DIR``: make a working directory from a bundled template."""
    p = _argument_parser(prog="navlab-new", description="Make a working directory from a "
                                "template: 'sim' (simulator + estimator ini files, data/, trajrate.py) "
                                "or 'real' (preproc, estimator and cov_matrix ini files, data/).")
    p.add_argument("kind", choices=("sim", "real"))
    p.add_argument("directory")
    p.add_argument("--vehicle", choices=("car", "walker", "auv", "ship"), default=None,
                   help="with 'real': template values for this vehicle, each with its reason "
                        "(default auv: the guide's HUGIN example)")
    p.add_argument("-q", "--quiet", action="store_true", help="print only warnings and errors")
    p.add_argument("--debug", action="store_true", help="show full tracebacks for user errors")
    args = p.parse_args(argv)

    def action():
        new = _load("navlab.templates", "new_workdir")
        written = new(args.kind, Path(args.directory), args.vehicle)
        if not args.quiet:
            what = f" for a {args.vehicle}" if args.vehicle else ""
            print(f"made {args.kind} working directory {args.directory}{what}")
            for path in written or ():
                print(f"  {path}")
    return _run(p.prog, args, action, console=argv is None)


def main_set(argv: Sequence[str] | None = None) -> int:
    """``navlab-set FILE key=value ...``: change keys of an ini file of a working directory."""
    p = _parser("navlab-set", "Change keys of an ini file of the working directory (only their "
                "values: comments and other lines stay; the old file is kept as FILE.bak), "
                "e.g. navlab-set estimator.ini use_NHC=0 std_w_NHC_y=0.2", plot_option=False)
    p.add_argument("file", metavar="FILE", help="estimator.ini, preproc.ini, cov_matrix.ini, ...")
    p.add_argument("assignments", nargs="+", metavar="KEY=VALUE")
    args = p.parse_args(argv)

    def action():
        wd = _workdir(args)
        path = _load("navlab.templates.setvalues", "set_values")(wd, args.file,
                                                                  args.assignments)
        if not args.quiet:
            print(f"{path}: set {', '.join(a.partition('=')[0] for a in args.assignments)} "
                  f"(old file: {path.name}.bak)")
    return _run(p.prog, args, action, console=argv is None)


def main_demo(argv: Sequence[str] | None = None) -> int:
    """``navlab-demo [DIR]``: simulate, estimate with smoothing, export and save figures, headless."""
    p = _argument_parser(prog="navlab-demo", description="Make a simulation working directory, "
                                "simulate, estimate with smoothing, export, and save the standard "
                                "figures as PNG (works with no display).")
    p.add_argument("directory", nargs="?", default="navlab-demo",
                   help="working directory to create or reuse (default: ./navlab-demo)")
    p.add_argument("--no-warmup", action="store_true",
                   help="on a cold numba cache, compile in the run itself instead of first in "
                        "parallel worker processes (navlab-warmup)")
    p.add_argument("-q", "--quiet", action="store_true", help="print only warnings and errors")
    p.add_argument("--debug", action="store_true", help="show full tracebacks for user errors")
    args = p.parse_args(argv)

    def action():
        from navlab.core.errors import NavlabError
        say = _say_compiling(args)
        warming = None
        if args.no_warmup:
            notice = _load("navlab.warmup", "compile_notice")("navlab-demo")
            if notice:
                say(notice)
        else:   # the warm-up's workers compile while the demo simulates (docs/performance.md)
            warming = _load("navlab.warmup", "start_warm")(
                "navlab-demo", notice=say, in_run=_load("navlab.warmup", "DEMO_IN_RUN"),
                demo=True)

        def finish(workdir):
            try:
                warming.finish(workdir)
            except NavlabError as err:      # the run compiles what is missing itself
                first = str(err).splitlines()[0]
                print(f"navlab-demo: warning: {first}; compiling in the run", file=sys.stderr)
        demo = _load("navlab.demo", "run_demo")
        try:
            demo(Path(args.directory), quiet=args.quiet,
                 after_simulation=finish if warming is not None else None)
        finally:
            if warming is not None:
                warming.cancel()
    return _run(p.prog, args, action, console=argv is None)


def main_warmup(argv: Sequence[str] | None = None) -> int:
    """``navlab-warmup``: compile navlab's numba kernels into the cache, in parallel processes."""
    p = _argument_parser(prog="navlab-warmup", description="Compile every numba kernel "
                                "navlab's commands use into numba's on-disk cache, in parallel "
                                "worker processes (once per installation; docs/performance.md).")
    p.add_argument("-j", "--jobs", type=int, metavar="N",
                   help="worker processes at a time (default: the number of cores)")
    p.add_argument("--task", action="append", metavar="NAME",
                   help="only this task (may be repeated; see --list)")
    p.add_argument("--if-cold", action="store_true",
                   help="only the tasks whose kernels are not in the cache (nothing when warm)")
    p.add_argument("--list", action="store_true",
                   help="list the tasks and whether their kernels are in the cache, then stop")
    p.add_argument("-q", "--quiet", action="store_true", help="print only warnings and errors")
    p.add_argument("--debug", action="store_true", help="show full tracebacks for user errors")
    args = p.parse_args(argv)

    def action():
        warm = importlib.import_module("navlab.warmup")
        if args.list:
            cold = warm.cold_tasks()
            for name, task in warm.TASKS.items():
                state = "not in the cache" if name in cold else "in the cache"
                print(f"{name:<16}{state:<18}about {task.cold_s:.0f} s alone")
            return
        res = warm.run_warmup(args.task, args.jobs, only_cold=args.if_cold,
                              progress=None if args.quiet else print)
        if not args.quiet:
            if res.tasks:
                print(f"navlab-warmup: {len(res.tasks)} task(s) in {res.wall_s:.1f} s with "
                      f"{res.jobs} worker process(es); numba's cache is warm")
            else:
                print("navlab-warmup: every kernel is in the cache already")
    return _run(p.prog, args, action, console=argv is None)


def main_tv(argv: Sequence[str] | None = None) -> int:
    """``navlab-tv``: make_and_save_sensor_tv: write <sensor>_tv_desired.txt from intervals and rates."""
    p = _argument_parser(prog="navlab-tv", description="Write <sensor>_tv_desired.txt (guide 5.1) "
                                "from intervals with a rate each, for <sensor>_tv_from_file = 1.")
    p.add_argument("sensor", metavar="SENSOR",
                   help="an aiding sensor (posm, depthm, DVL, cmps, ...: navlab.sensors)")
    p.add_argument("--interval", nargs=3, type=float, action="append", default=[],
                   metavar=("T0", "T1", "RATE_HZ"), help="an interval and its rate (may be repeated)")
    p.add_argument("--file", metavar="F", help="read 'T0 T1 RATE_HZ' lines from this file")
    p.add_argument("-C", "--workdir", default=".", metavar="DIR",
                   help="working directory (default: the current directory)")
    p.add_argument("-q", "--quiet", action="store_true", help="print only warnings and errors")
    p.add_argument("--debug", action="store_true", help="show full tracebacks for user errors")
    args = p.parse_args(argv)

    def action():
        from navlab.core.errors import ConfigError
        tv_mod = "navlab.simulator.timevectors"
        intervals = [tuple(i) for i in args.interval]
        if args.file:
            parse = _load(tv_mod, "parse_tv_intervals")
            try:
                text = Path(args.file).read_text(encoding="utf-8", errors="replace")
            except OSError as exc:
                raise ConfigError(f"cannot read: {exc.strerror}", file=args.file) from exc
            intervals += list(parse(text, source=args.file))
        if not intervals:
            raise ConfigError("give at least one --interval T0 T1 RATE_HZ or a --file")
        make = _load(tv_mod, "make_and_save_sensor_tv")
        path = make(_workdir(args), args.sensor, intervals)
        if not args.quiet:
            print(f"wrote {path}")
    return _run(p.prog, args, action, console=argv is None)


def main_batch(argv: Sequence[str] | None = None) -> int:
    """``navlab-batch study.ini`` (run a study) or ``navlab-batch plot study.ini`` (its figures)."""
    console = argv is None
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["plot"]:
        p = _argument_parser(prog="navlab-batch plot", description="Figures of a study "
                                    "(docs/batch.md): accuracy against each varied key with the "
                                    "spread over the seeds and the predicted std, ANEES with "
                                    "its bounds, one figure per window.")
        p.add_argument("study", metavar="STUDY_INI")
        p.add_argument("--save", metavar="DIR", help="save the figures as PNG into DIR, headless")
        p.add_argument("-q", "--quiet", action="store_true", help="print only warnings and errors")
        p.add_argument("--debug", action="store_true", help="show full tracebacks for user errors")
        args = p.parse_args(argv[1:])

        def plot_action():
            plot = _load("navlab.batch.plot", "plot_study")
            for path in plot(Path(args.study), save=args.save) or ():
                if not args.quiet:
                    print(f"wrote {path}")
        return _run(p.prog, args, plot_action, console=console)
    p = _argument_parser(prog="navlab-batch", description="Sensor trade studies and Monte "
                                "Carlo (docs/batch.md): run the cases of STUDY_INI (vary/link "
                                "lines, seeds) as working directories runs/<case>/<seed>/ and "
                                "write study_results.csv and study_summary.csv. "
                                "'navlab-batch plot STUDY_INI' draws the figures.")
    p.add_argument("study", metavar="STUDY_INI")
    p.add_argument("-j", "--jobs", type=int, metavar="N",
                   help="local worker processes (default: all cores; 1: in this process)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="submit the runs to this Dask scheduler (needs navlab[cluster])")
    p.add_argument("--connect-timeout", type=float, default=30.0, metavar="S",
                   help="with --scheduler: seconds to wait for the scheduler (default 30; a "
                        "refused connection fails at once)")
    p.add_argument("--dask-local", type=int, metavar="N",
                   help="start a Dask LocalCluster of N worker processes and use it")
    p.add_argument("--no-shared-fs", action="store_true",
                   help="with a cluster: the workers send the run folders back to this machine")
    p.add_argument("--no-warmup", action="store_true",
                   help="on a Dask cluster: no navlab-warmup before each worker's first run "
                        "(a worker with a cold cache then compiles in its first run)")
    p.add_argument("--retry-failed", action="store_true", help="run the failed runs again")
    p.add_argument("--scratch", metavar="DIR", default="auto",
                   help="build every run in DIR (fast and local to each worker, e.g. /dev/shm) "
                        "and write only what it keeps under runs/ (default: /dev/shm for the "
                        "local pool when it has room)")
    p.add_argument("--no-scratch", action="store_true",
                   help="build every run in place under runs/")
    p.add_argument("-q", "--quiet", action="store_true",
                   help="print only warnings and errors (no progress bar)")
    p.add_argument("--debug", action="store_true", help="show full tracebacks for user errors")
    args = p.parse_args(argv)

    def action():
        run = _load("navlab.batch.runner", "run_study")
        res = run(Path(args.study), jobs=args.jobs, scheduler=args.scheduler,
                  dask_local=args.dask_local, shared_fs=not args.no_shared_fs,
                  quiet=args.quiet, retry_failed=args.retry_failed,
                  scratch=None if args.no_scratch else args.scratch,
                  connect_timeout=args.connect_timeout, warmup=not args.no_warmup)
        if res.n_failed:
            print(f"navlab-batch: {res.n_failed} run(s) failed (status column of "
                  f"{res.results_csv})", file=sys.stderr)
    return _run(p.prog, args, action, console=console)


def main_allan(argv: Sequence[str] | None = None) -> int:
    """``navlab-allan``: IMU noise parameters from the Allan deviation of a static record."""
    p = _parser("navlab-allan", "Overlapping Allan deviation of a static IMU record (data/ or an "
                "IMU CSV file), the fitted noise terms (ARW/VRW, bias instability, RRW, Markov "
                "bias) and the matching estimator.ini / IMU_sim.ini lines "
                "(docs/noise-parameters.md).",
                plot_option=False)
    p.add_argument("--imu-csv", metavar="FILE", help="analyse this IMU CSV file instead of data/")
    p.add_argument("--columns", metavar="COLS",
                   help="with --imu-csv: the 7 columns time, gyro x y z, acc x y z (names or "
                        "1-based numbers; default navlab's SI header t_gpst_unix_s, gyro_x_radps "
                        "... acc_z_mps2)")
    p.add_argument("--delimiter", default="auto", help="with --imu-csv: , ; tab | space or auto")
    p.add_argument("--time-unit", default="s", help="with --imu-csv: s, ms, us or ns")
    p.add_argument("--gyro-unit", default="rad/s", help="with --imu-csv: rad/s, deg/s or deg/h")
    p.add_argument("--acc-unit", default="m/s^2", help="with --imu-csv: m/s^2, g or mg")
    p.add_argument("--axes", metavar="AXES",
                   help="axes to analyse: gyro_x gyro_y gyro_z acc_x acc_y acc_z (or gx .. az, "
                        "gyro, acc; default all)")
    p.add_argument("--save", metavar="DIR", help="save the figures into DIR, headless")
    p.add_argument("--write", action="store_true",
                   help="put the values into estimator.ini and IMU_sim.ini (keeps <file>.bak)")
    args = p.parse_args(argv)

    def action():
        wd = _workdir(args)
        run = _load("navlab.preproc.allan_run", "run_allan")
        opts = None
        if args.imu_csv is not None:
            cols = _load("navlab.preproc.allan_run", "parse_columns")
            opts = dict(columns=None if args.columns is None else cols(args.columns),
                        delimiter=args.delimiter, time_unit=args.time_unit,
                        gyro_unit=args.gyro_unit, acc_unit=args.acc_unit)
        res = run(wd, imu_csv=args.imu_csv, csv_options=opts, axes=args.axes, save=args.save,
                  write=args.write)
        if not args.quiet:
            print(res.report)
            for path in res.figures:
                print(f"wrote {path}")
            for path, backup in res.written:
                print(f"wrote {path} (old file: {backup})")
    return _run(p.prog, args, action, console=argv is None)


def main_plan(argv: Sequence[str] | None = None) -> int:
    """``navlab-plan``: the mission of mission.ini: track, depth profile, sensor availability."""
    p = _parser("navlab-plan", "Plan the mission of mission.ini (docs/mission-planning.md): the "
                "track steered on the simulator grid of simulator.ini, its depth profile over "
                "the seabed and when each sensor measures; prints a summary and draws the "
                "figure.")
    p.add_argument("--save", metavar="DIR",
                   help="save the figure as DIR/mission_plan.png, headless (without a display, "
                        "or with --no-plot, it goes into the working directory)")
    args = p.parse_args(argv)

    def action():
        wd = _workdir(args)
        run = _load("navlab.simulator.mission.run", "run_plan")
        save = wd if args.save is None and args.no_plot else args.save
        res = run(wd, save=save, show=False if save is not None else None)
        if not args.quiet:
            print(res.report)
            for path in res.figures:
                print(f"wrote {path}")
    return _run(p.prog, args, action, console=argv is None)


def main_calib(argv: Sequence[str] | None = None) -> int:
    """``navlab-calib``: DVL calibration from the data (scale factor, misalignment, lever arm)."""
    p = _parser("navlab-calib", "Run the filter and smoother with the DVL calibration blocks on "
                "(in the scratch copy navlab-calib/; estimator.ini and data/results/est are not "
                "changed), report each value with its smoothed and prior std and print the "
                "matching preproc.ini lines (docs/marine.md).")
    p.add_argument("--blocks", metavar="LIST", default=None,
                   help="calibration blocks, comma separated (default DVL_sf,DVL_misalign,"
                        "DVL_lever; a further DVL of sensors.ini: DVL2_sf,DVL2_misalign,"
                        "DVL2_lever; several DVLs' blocks in one run)")
    p.add_argument("--save", metavar="FILE",
                   help="write the convergence figure (PNG) to FILE instead of "
                        "navlab-calib/calib_convergence.png")
    p.add_argument("--write", action="store_true",
                   help="put the preproc.ini lines into preproc.ini (keeps preproc.ini.bak)")
    args = p.parse_args(argv)

    def action():
        wd = _workdir(args)
        blocks = _load("navlab.estimator.calib", "parse_blocks")(args.blocks)
        res = _load("navlab.estimator.calib", "run_calib")(
            wd, blocks, write=args.write, save=args.save, plot=not args.no_plot,
            quiet=args.quiet)
        if not args.quiet:
            print(res.report)
            if res.figure is not None:
                print(f"wrote {res.figure}")
            for path, backup in res.written:
                print(f"wrote {path} (old file: {backup})")
    return _run(p.prog, args, action, console=argv is None)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main_sim())
