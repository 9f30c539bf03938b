"""The argument parser of ``ilc-cosim``: every command and argument with its help.

Conventions: ``--out DIR`` is always the directory the command writes (a file a command
writes has its own flag: ``build-fmu --fmu-out FILE``, ``design --toml-out FILE``, ``plot
--png-out FILE``); ``--overwrite`` is needed wherever an existing file or directory would
be replaced; counts are integers >= 1 and say so when they are not.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable

__all__ = ["build_parser", "version_text", "positive_int", "DEPRECATED"]

#: deprecated spellings still accepted: flag -> what replaces it
DEPRECATED = {"build-fmu --out": "--fmu-out", "design --out FILE.toml": "--toml-out",
              "plot --out FILE.png": "--png-out"}


def version_text() -> str:
    """``ilc-cosim X.Y.Z`` (the installed distribution's version)."""
    import importlib.metadata

    try:
        return f"ilc-cosim {importlib.metadata.version('ilc-cosim')}"
    except importlib.metadata.PackageNotFoundError:  # run from a source tree
        return "ilc-cosim (not installed)"


def positive_int(text: str) -> int:
    """An argparse type: an integer >= 1 (the error names the flag, not a file)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {value}")
    return value


def _non_negative_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0, got {value}")
    return value


def _experiment_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument("experiment", nargs="?", metavar="EXPERIMENT",
                   help="experiment TOML file or built-in name: paper (default), "
                        "paper-literal, paper-model-based")


def _analysis_options(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("identification of a third-party FMU (overrides [analysis])")
    g.add_argument("--horizon", type=positive_int, metavar="STEPS",
                   help="steps identified (default 300)")
    g.add_argument("--method", choices=("auto", "batched", "state", "pulse"),
                   help="identification method (default auto)")
    g.add_argument("--operating-point", type=float, nargs="+", metavar="U",
                   help="constant input to identify about, one value per input")
    g.add_argument("--eps", type=float, metavar="DU", help="pulse amplitude (input units)")
    g.add_argument("--seed", type=int, help="seed of the random check input")
    g.add_argument("--no-check", action="store_true",
                   help="skip the error estimate against a random input")


def _overwrite(p: argparse.ArgumentParser, what: str) -> None:
    p.add_argument("--overwrite", action="store_true", help=f"replace {what} if it exists")


def build_parser(commands: dict[str, Callable]) -> argparse.ArgumentParser:
    """The parser; ``commands`` maps each command name to the function that runs it."""
    p = argparse.ArgumentParser(
        prog="ilc-cosim", description="Iterative learning control by co-simulation: run "
        "learning experiments against an FMU, analyse their convergence, and report.",
        epilog="Exit codes: 0 success, 1 a law diverged or a check failed, 2 bad input, 3 an "
               "FMU failed, 130 interrupted. 'ilc-cosim COMMAND --help' for a command.")
    p.add_argument("--debug", action="store_true",
                   help="print the traceback of an error (default: one line)")
    p.add_argument("--version", action="version", version=version_text(),
                   help="print the version and exit")
    common = argparse.ArgumentParser(add_help=False)  # --debug after the command too
    common.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                        help="print the traceback of an error (default: one line)")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")

    def add(name: str, help_text: str) -> argparse.ArgumentParser:
        q = sub.add_parser(name, parents=[common], help=help_text, description=help_text)
        q.set_defaults(func=commands[name])
        return q

    run = add("run", "run an experiment (default: the paper's), analyse it and write the "
                     "report")
    _experiment_arg(run)
    run.add_argument("--out", metavar="DIR", help="run directory to write (default: "
                                                   "runs/<name>)")
    run.add_argument("--report-dir", metavar="DIR",
                     help="report directory to write (default: reports/<name>)")
    run.add_argument("--no-report", action="store_true", help="write no report")
    run.add_argument("--no-analysis", action="store_true",
                     help="skip the convergence analysis (for an FMU: its identification)")
    run.add_argument("--iterations", type=positive_int, metavar="N",
                     help="number of trials per law, overriding the file's (with --resume: "
                          "the new total)")
    _overwrite(run, "the run directory and the report directory")
    run.add_argument("--resume", metavar="RUN_DIR",
                     help="continue an interrupted or finished run from its last complete trial")
    run.add_argument("--store", metavar="WHICH",
                     help='which trials keep full signals: "all", "every:N", "milestones" '
                          "(overrides the file's [output] store)")
    run.add_argument("--quiet", action="store_true", help="no progress output")
    run.add_argument("--claim", action="store_true",
                     help="also judge the paper's claim (fixed vs self-learning law, three "
                          "protocols; about a minute) into claim.json and the report")
    _analysis_options(run)

    bandwidth = add("bandwidth", "the Q-filter trade-off of one law: predicted and observed "
                                 "rate and error over a range of cut-offs, both filter methods")
    _experiment_arg(bandwidth)
    bandwidth.add_argument("--law", default="pd", metavar="NAME",
                           help="the law to study (default pd)")
    bandwidth.add_argument("--cutoffs", type=float, nargs="+", metavar="HZ",
                           default=[0.5, 1.0, 2.0, 4.0, 8.0, 20.0, 50.0],
                           help="Q-filter cut-offs, Hz (default 0.5 1 2 4 8 20 50)")
    bandwidth.add_argument("--trials", type=positive_int, default=150, metavar="N",
                           help="trials of each co-simulation (default 150)")
    bandwidth.add_argument("--out", metavar="DIR",
                           help="directory to write bandwidth.json and bandwidth.png into "
                                "(default: runs/<name>)")
    _overwrite(bandwidth, "bandwidth.json and bandwidth.png")

    claim = add("claim", "judge the paper's claim: is self-learning PD-ILC faster and more "
                         "accurate than fixed-gain PD-ILC?")
    _experiment_arg(claim)
    claim.add_argument("--out", metavar="DIR",
                       help="run directory to write claim.json into (default: runs/<name>)")
    claim.add_argument("--trials", type=positive_int, default=100, metavar="N",
                       help="trials per run (>= 30; default 100)")
    _overwrite(claim, "claim.json")
    claim.add_argument("--quiet", action="store_true", help="no progress message")

    analyze = add("analyze", "convergence analysis of an experiment's laws")
    _experiment_arg(analyze)
    analyze.add_argument("--out", metavar="DIR",
                         help="run directory to write analysis.json into (default: "
                              "runs/<name>)")
    analyze.add_argument("--strict", action="store_true",
                         help="exit 1 unless every law is guaranteed to converge")
    _overwrite(analyze, "analysis.json")
    _analysis_options(analyze)

    design = add("design", "design each law's Q-filter so that learning contracts; write the "
                           "designed experiment as TOML")
    _experiment_arg(design)
    design.add_argument("--out", metavar="DIR",
                        help="directory to write <name>-designed.toml into (default: .)")
    design.add_argument("--toml-out", metavar="FILE",
                        help="the designed experiment file (default: DIR/<name>-designed.toml)")
    design.add_argument("--margin", type=float, default=0.01,
                        help="required contraction per trial at every frequency (default 0.01)")
    design.add_argument("--check-trials", type=_non_negative_int, default=100, metavar="N",
                        help="trials of the co-simulation check (0: none; default 100)")
    _overwrite(design, "the designed experiment file")
    design.add_argument("--quiet", action="store_true", help="no progress output")

    build = add("build-fmu", "generate and compile a built-in model's FMU")
    build.add_argument("--model", default="robot3r",
                       help="built-in model (casadi_models/<model>.py; default robot3r)")
    build.add_argument("--fmi-version", type=int, choices=(2, 3), default=2,
                       help="FMI version of the FMU (default 2)")
    build.add_argument("--n-substeps", type=positive_int, default=1, metavar="N",
                       help="RK4 steps per communication step (default 1)")
    build.add_argument("--fmu-out", metavar="FILE",
                       help="FMU file to write (default: the cached fmus/ location)")
    build.add_argument("--out", dest="fmu_out_deprecated", metavar="FILE",
                       help="deprecated spelling of --fmu-out")
    _overwrite(build, "the FMU file given by --fmu-out")

    init = add("init", "write an experiment file to start from (the paper's arm and laws), "
                       "named after the file")
    init.add_argument("file", metavar="FILE.toml",
                      help="experiment file to write; its stem becomes the experiment's name")
    _overwrite(init, "the file")

    report = add("report", "write the HTML and PDF report of a run or sweep directory")
    report.add_argument("run_dir", metavar="DIR", help="run directory, or sweep directory "
                                                       "(one holding index.json)")
    report.add_argument("--out", metavar="DIR",
                        help="report directory to write (default: reports/<name> for a run, "
                             "the sweep directory itself for a sweep)")
    report.add_argument("--format", nargs="+", choices=("html", "pdf"), default=["html", "pdf"],
                        help="formats to write (default: html pdf)")
    _overwrite(report, "an existing report in the directory")

    baseline = add("baseline", "save or check a regression baseline of a run's error curves")
    baseline.add_argument("action", choices=("save", "check"),
                          help="save: write the run's curves as the baseline; check: compare "
                               "the run against it (exit 1 on a regression)")
    baseline.add_argument("run_dir", metavar="RUN_DIR", help="run directory")
    baseline.add_argument("baseline_dir", metavar="BASELINE_DIR",
                          help="baseline directory (curves.csv and policy.json)")
    baseline.add_argument("--rtol", type=float, help="relative tolerance (overrides policy.json)")
    baseline.add_argument("--atol", type=float, help="absolute tolerance, signal units "
                                                     "(overrides policy.json)")
    baseline.add_argument("--plot", metavar="FILE.png",
                          help="check only: write a baseline-vs-current figure here")
    _overwrite(baseline, "save only: an existing baseline")

    show = add("show", "what a run directory holds: verdicts, errors, warnings")
    show.add_argument("run_dir", metavar="RUN_DIR", help="run directory")

    compare = add("compare", "compare the final errors of two runs")
    compare.add_argument("run_a", metavar="RUN_A", help="first run directory")
    compare.add_argument("run_b", metavar="RUN_B", help="second run directory")
    compare.add_argument("--out", metavar="DIR",
                         help="directory to write comparison.png and comparison.csv into")
    _overwrite(compare, "comparison.png and comparison.csv")

    plot = add("plot", "plot one signal of one trial of a run")
    plot.add_argument("run_dir", metavar="RUN_DIR", help="run directory")
    plot.add_argument("--iteration", type=positive_int, required=True, metavar="K",
                      help="trial number (1-based)")
    plot.add_argument("--signal", required=True, help="output or input name, e.g. q1, tau1")
    plot.add_argument("--field", choices=("y", "u", "u_ff", "e", "de", "kp", "kd"),
                      help="recorded array (default: y for an output, u for an input)")
    plot.add_argument("--law", action="append", help="only this law (repeatable)")
    plot.add_argument("--out", metavar="DIR",
                      help="directory to write <name>_<signal>_it<K>.png into (default: .)")
    plot.add_argument("--png-out", metavar="FILE", help="the PNG file to write (instead)")
    _overwrite(plot, "the PNG file")

    sweep = add("sweep", "run a parameter sweep or Monte Carlo study and write its report")
    sweep.add_argument("sweep", metavar="SWEEP.toml", help="sweep TOML file")
    sweep.add_argument("--executor", choices=["local", "dask", "serial"], default=None,
                       help="where points run: local processes (default), a Dask cluster, "
                            "or serially in this process")
    sweep.add_argument("--scheduler", help="Dask scheduler address, e.g. tcp://host:8786")
    sweep.add_argument("--workers", type=positive_int, metavar="N",
                       help="pool size / local Dask cluster workers")
    sweep.add_argument("--out", metavar="DIR",
                       help="sweep directory to write (default: sweeps/<name>; rerunning "
                            "into it computes only the missing points)")
    sweep.add_argument("--quiet", action="store_true", help="no progress output")
    sweep.add_argument("--worker-timeout", type=float, default=60.0, metavar="S",
                       help="Dask: seconds to wait with no worker left before stopping "
                            "(finished points are kept; rerun to resume)")
    return p
