"""Command-line interface: a thin layer over the library.

Exit codes: 0 success; 1 a law diverged (or a check failed); 2 bad input (configuration,
FMU, files, output folders), 3 an FMU failed (verdict ``fmu_error``: an FMI error, a
crash, a hang, ``exit()``), 130 interrupted (Ctrl-C; completed trials are saved). Every
failure is one line on stderr; ``--debug`` adds the traceback.
"""

from __future__ import annotations

import argparse
import sys
import traceback
from collections.abc import Sequence
from pathlib import Path

from ilc_cosim.exceptions import FmuFailure, IlcError, RunInterrupted

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT, EXIT_FMU, EXIT_INTERRUPTED = 0, 1, 2, 3, 130

__all__ = ["main"]


def _cmd_run(args: argparse.Namespace) -> int:
    from ilc_cosim.master.experiment import run_experiment
    from ilc_cosim.results.run_store import load_run, save_run

    cfg = _experiment(args.experiment)
    if args.iterations is not None:
        import dataclasses

        cfg = dataclasses.replace(cfg, iterations=args.iterations)
    out = Path(args.out) if args.out else Path("runs") / cfg.name
    report_dir = Path(args.report_dir) if args.report_dir else Path("reports") / cfg.name
    _preflight(cfg, out, args.overwrite, () if args.no_report else (report_dir,))
    try:
        result = run_experiment(cfg, quiet=args.quiet)
    except RunInterrupted as stop:
        if stop.result is None:
            print("interrupted before any trial completed; nothing saved", file=sys.stderr)
        else:
            save_run(stop.result, out, overwrite=args.overwrite)
            kept = ", ".join(f"{lr.law.name} {len(lr.trials)}" for lr in stop.result.laws)
            print(f"interrupted: completed trials saved to {out} ({kept})", file=sys.stderr)
        return EXIT_INTERRUPTED
    save_run(result, out, overwrite=args.overwrite)
    print(f"run written to {out}")
    if not args.no_analysis and cfg.plant.fmu is None:
        _analyze_into(cfg, out, result)
    for lr in result.laws:
        m = lr.metrics[-1]
        errs = ", ".join(f"{k} {v:.3e}" for k, v in m.max_abs_error.items())
        print(f"  {lr.law.name}: {lr.verdict.status} after {lr.verdict.iterations} trials; "
              f"final max|e|: {errs}")
    if not args.no_report:
        from ilc_cosim.report import write_report

        written = write_report(load_run(out), report_dir, formats=("html", "pdf"))
        for path in written:
            print(f"report written to {path}")
    failed = [lr for lr in result.laws if lr.verdict.status == "fmu_error"]
    if failed:
        print(f"error: law {failed[0].law.name!r}: the FMU failed: {failed[0].verdict.reason}",
              file=sys.stderr)
        return EXIT_FMU
    if not result.ok:
        bad = next(lr for lr in result.laws if not lr.verdict.ok)
        print(f"error: law {bad.law.name!r} diverged: {bad.verdict.reason}", file=sys.stderr)
        return EXIT_FAILED
    return EXIT_OK


def _preflight(cfg, out: Path, overwrite: bool, report_dirs: tuple[Path, ...]) -> None:
    """Refuse, before anything runs, what would fail later: a taken run directory, invalid
    plant parameters, unwritable output folders, results too large for disk or memory."""
    from ilc_cosim.master.plant_setup import check_parameters
    from ilc_cosim.results.budget import check_run_resources
    from ilc_cosim.results.run_store import check_run_target

    check_run_target(out.resolve(), overwrite=overwrite)
    check_parameters(cfg.plant)
    check_run_resources(cfg, out, report_dirs)


def _experiment(path: str | None):
    from ilc_cosim.config import resolve_experiment

    return resolve_experiment(path)


def _analyze_into(cfg, out: Path, result=None) -> list:
    from ilc_cosim.analysis import analyze_experiment, format_table, write_analysis

    along = None
    if result is not None:  # self-learning laws: also along their first recorded trial
        along = {lr.law.name: (lr.trials[0].e, lr.trials[0].de) for lr in result.laws
                 if lr.trials}
    reports = analyze_experiment(cfg, along=along) if cfg.plant.fmu is None else \
        analyze_experiment(cfg)
    predictions = _predictions(cfg, result) if result is not None else None
    path = write_analysis(reports, out, predictions=predictions)
    print(format_table(reports))
    print(f"analysis written to {path}")
    return reports


def _predictions(cfg, result) -> dict | None:
    """Predicted input changes per law, from the run's first change (built-in models)."""
    if cfg.plant.fmu is not None:
        return None
    from ilc_cosim.analysis import linearise_experiment
    from ilc_cosim.analysis.prediction import predicted_input_changes

    le = linearise_experiment(cfg)
    out = {}
    for lr in result.laws:
        if len(lr.trials) < 2 or lr.law.model_based is not None:  # no learning map
            continue
        first = lr.trials[1].u_ff - lr.trials[0].u_ff
        out[lr.law.name] = predicted_input_changes(le, lr.law, first,
                                                   len(lr.metrics)).tolist()
    return out


def _cmd_analyze(args: argparse.Namespace) -> int:
    cfg = _experiment(args.experiment)
    out = Path(args.out) if args.out else Path("runs") / cfg.name
    out.mkdir(parents=True, exist_ok=True)
    reports = _analyze_into(cfg, out)
    if args.strict and not all(r.converges for r in reports):
        bad = [r.law for r in reports if not r.converges]
        print(f"error: convergence not guaranteed for {', '.join(bad)}", file=sys.stderr)
        return 1
    return 0


def _cmd_design(args: argparse.Namespace) -> int:
    from ilc_cosim.analysis.design import design_experiment
    from ilc_cosim.atomic import atomic_write_text

    cfg = _experiment(args.experiment)
    out = Path(args.out) if args.out else Path(f"{cfg.name}-designed.toml")
    if out.exists() and not args.overwrite:
        raise FileExistsError(f"{out}: exists; pass --overwrite to replace it")
    design = design_experiment(cfg, margin=args.margin, check_trials=args.check_trials,
                               quiet=args.quiet)
    for d in design.designs:
        cut = "no filter" if d.cutoff is None else f"{d.cutoff:g} Hz"
        print(f"  {d.law}: {cut} -- {d.reason}")
        print(f"      lifted check: {d.verdict}, ||T||_2 {d.norm_bound:.4g}, rate "
              f"{d.growth_rate:.4g}/trial, peak ||T^k|| {d.transient_peak:.3g}")
        c = design.check.get(d.law)
        if c:
            print(f"      co-simulation, {c['trials']} trials: max|e| {c['first']:.3g} -> "
                  f"{c['last']:.3g} ({'settled' if c['settled'] else 'not settled'}), "
                  f"peak |u| {c['peak_input']:.4g}")
    atomic_write_text(out, design.toml)
    print(f"designed experiment written to {out} ({design.seconds:.1f} s)")
    return 0 if all(d.feasible for d in design.designs) else 1


def _cmd_build_fmu(args: argparse.Namespace) -> int:
    from ilc_cosim.export import ensure_fmu, export_fmu
    from ilc_cosim.model import load_builtin_model

    if args.out:
        path = export_fmu(
            load_builtin_model(args.model), Path(args.out), fmi_version=args.fmi_version,
            n_substeps=args.n_substeps,
        )
    else:
        path = ensure_fmu(args.model, fmi_version=args.fmi_version, n_substeps=args.n_substeps)
    print(path)
    return 0


def _cmd_init(args: argparse.Namespace) -> int:
    from ilc_cosim.atomic import atomic_write_text
    from ilc_cosim.config import paper_toml_text

    path = Path(args.file)
    if path.exists() and not args.overwrite:
        raise FileExistsError(f"{path}: exists; pass --overwrite to replace it")
    atomic_write_text(path, paper_toml_text())
    print(f"experiment template written to {path}")
    return 0


def _cmd_report(args: argparse.Namespace) -> int:
    from ilc_cosim.report import write_report, write_sweep_report
    from ilc_cosim.results.run_store import load_run

    if (Path(args.run_dir) / "index.json").is_file():  # a sweep directory
        for path in write_sweep_report(args.run_dir, formats=tuple(args.format)):
            print(f"report written to {path}")
        return 0
    run = load_run(args.run_dir)
    out = Path(args.out) if args.out else Path("reports") / run.info["name"]
    for path in write_report(run, out, formats=tuple(args.format)):
        print(f"report written to {path}")
    return 0


def _cmd_baseline(args: argparse.Namespace) -> int:
    from ilc_cosim.results.regression import baseline_main_check, baseline_main_save

    if args.action == "save":
        return baseline_main_save(args.run_dir, args.baseline_dir, args.rtol, args.atol)
    plot = Path(args.plot) if args.plot else None
    return baseline_main_check(args.run_dir, args.baseline_dir, args.rtol, args.atol, plot)


def _cmd_sweep(args: argparse.Namespace) -> int:
    """``ilc-cosim sweep SWEEP.toml``: run a sweep, print where its results are, write its
    report. 0 when every point has a result and none failed (diverged points are results);
    1 when points failed or are missing; 2 for bad input."""
    from ilc_cosim.report import write_sweep_report
    from ilc_cosim.sweep import load_sweep, run_sweep

    spec = load_sweep(args.sweep)
    out_dir = Path(args.out) if args.out else Path("sweeps") / spec.name
    try:
        result = run_sweep(spec, out_dir=out_dir, executor=args.executor or "local",
                           workers=args.workers, scheduler=args.scheduler, quiet=args.quiet,
                           worker_timeout=args.worker_timeout)
    except KeyboardInterrupt:
        from ilc_cosim.sweep.store import load_points

        n = len(load_points(out_dir))
        print(f"interrupted: {n} finished points are saved in {out_dir}; rerun the same "
              "command to compute the others", file=sys.stderr)
        return EXIT_INTERRUPTED
    n = len(result.points) + len(result.missing)
    print(f"sweep written to {result.out_dir} ({len(result.computed)} of {n} points "
          f"computed now)")
    print(f"  ok {result.count('ok')}, diverged {result.count('diverged')}, "
          f"failed {result.count('failed')}, missing {len(result.missing)}")
    print(f"  table: {result.out_dir / 'summary.csv'}")
    for p in result.points:
        if p["status"] == "failed":
            print(f"  point {p['index']} failed: {p['reason']}", file=sys.stderr)
    if result.stopped:
        print(f"error: sweep stopped: {result.stopped}", file=sys.stderr)
    if result.points:
        for report in write_sweep_report(result.out_dir):
            print(f"  report: {report}")
    return 1 if result.missing or result.count("failed") else 0


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="ilc-cosim", description="Iterative learning control by co-simulation."
    )
    p.add_argument("--debug", action="store_true",
                   help="print the traceback of an error (default: one line)")
    common = argparse.ArgumentParser(add_help=False)  # --debug after the command too
    common.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                        help=argparse.SUPPRESS)
    sub = p.add_subparsers(dest="command", required=True)

    def add_parser(name: str, **kw) -> argparse.ArgumentParser:
        return sub.add_parser(name, parents=[common], **kw)

    run = add_parser("run", help="run an experiment (default: the paper's)")
    run.add_argument("experiment", nargs="?",
                     help="experiment TOML file or built-in name: paper (default), "
                          "paper-literal, paper-model-based")
    run.add_argument("--out", help="run directory (default: runs/<name>)")
    run.add_argument("--report-dir", help="report directory (default: reports/<name>)")
    run.add_argument("--no-report", action="store_true", help="skip report generation")
    run.add_argument("--no-analysis", action="store_true",
                     help="skip the convergence analysis (built-in models only)")
    run.add_argument("--iterations", type=int, help="override the number of iterations")
    run.add_argument("--overwrite", action="store_true", help="replace an existing run")
    run.add_argument("--quiet", action="store_true", help="no progress bar")
    run.set_defaults(func=_cmd_run)

    analyze = add_parser("analyze", help="convergence analysis of an experiment's laws")
    analyze.add_argument("experiment", nargs="?",
                         help="experiment TOML file or built-in name (default: paper)")
    analyze.add_argument("--out", help="run directory for analysis.json (default: runs/<name>)")
    analyze.add_argument("--strict", action="store_true",
                         help="exit 1 unless every law is guaranteed to converge")
    analyze.set_defaults(func=_cmd_analyze)

    design = add_parser(
        "design", help="design each law's Q-filter so that learning contracts; write TOML")
    design.add_argument("experiment", nargs="?",
                        help="experiment TOML file or built-in name (default: paper)")
    design.add_argument("--out", help="designed experiment file (default: <name>-designed.toml)")
    design.add_argument("--margin", type=float, default=0.01,
                        help="required contraction per trial at every frequency (default 0.01)")
    design.add_argument("--check-trials", type=int, default=100,
                        help="trials of the co-simulation check (0: none; default 100)")
    design.add_argument("--overwrite", action="store_true", help="replace an existing file")
    design.add_argument("--quiet", action="store_true", help="no progress bar")
    design.set_defaults(func=_cmd_design)

    build = add_parser("build-fmu", help="generate and compile the built-in model's FMU")
    build.add_argument("--model", default="robot3r")
    build.add_argument("--fmi-version", type=int, choices=(2, 3), default=2)
    build.add_argument("--n-substeps", type=int, default=1)
    build.add_argument("--out", help="FMU path (default: the cached fmus/ location)")
    build.set_defaults(func=_cmd_build_fmu)

    init = add_parser("init", help="write a commented experiment template")
    init.add_argument("file")
    init.add_argument("--overwrite", action="store_true")
    init.set_defaults(func=_cmd_init)

    report = add_parser("report",
                            help="write the HTML/PDF report of a run or sweep directory")
    report.add_argument("run_dir")
    report.add_argument("--out", help="report directory (default: reports/<name>)")
    report.add_argument("--format", nargs="+", choices=("html", "pdf"), default=["html", "pdf"])
    report.set_defaults(func=_cmd_report)

    baseline = add_parser("baseline", help="save or check a regression baseline of a run")
    baseline.add_argument("action", choices=("save", "check"))
    baseline.add_argument("run_dir")
    baseline.add_argument("baseline_dir")
    baseline.add_argument("--rtol", type=float, help="relative tolerance (overrides policy.json)")
    baseline.add_argument("--atol", type=float, help="absolute tolerance, signal units")
    baseline.add_argument("--plot", help="check only: write baseline-vs-current PNG here")
    baseline.set_defaults(func=_cmd_baseline)

    sweep = add_parser("sweep", help="run a parameter sweep / Monte Carlo study")
    sweep.add_argument("sweep", help="sweep TOML file")
    sweep.add_argument("--executor", choices=["local", "dask", "serial"], default=None)
    sweep.add_argument("--scheduler", help="Dask scheduler address, e.g. tcp://host:8786")
    sweep.add_argument("--workers", type=int, help="pool size / local Dask cluster workers")
    sweep.add_argument("--out", help="output directory (default sweeps/<name>)")
    sweep.add_argument("--quiet", action="store_true")
    sweep.add_argument("--worker-timeout", type=float, default=60.0,
                       help="Dask: seconds to wait with no worker left before stopping "
                            "(finished points are kept; rerun to resume)")
    sweep.set_defaults(func=_cmd_sweep)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI with ``argv`` (default ``sys.argv[1:]``); return the exit code.

    0 success, 1 a law diverged / a check failed, 2 bad input, 3 an FMU failed,
    130 interrupted; an error is one line on stderr (``--debug``: with its traceback).
    """
    args = _parser().parse_args(argv)
    try:
        return args.func(args)
    except KeyboardInterrupt:
        return _fail(args, "interrupted", EXIT_INTERRUPTED)
    except FmuFailure as exc:
        return _fail(args, f"error: {exc}", EXIT_FMU)
    except (IlcError, OSError) as exc:
        return _fail(args, f"error: {exc}", EXIT_BAD_INPUT)
    except Exception as exc:  # a bug: still one line, the traceback with --debug
        return _fail(args, f"error: internal error: {type(exc).__name__}: {exc} (rerun with "
                     "--debug for the traceback)", EXIT_FAILED)


def _fail(args: argparse.Namespace, message: str, code: int) -> int:
    """Print ``message`` (its first line only, unless ``--debug``) and return ``code``."""
    if getattr(args, "debug", False):
        traceback.print_exc()
        print(message, file=sys.stderr)
    else:
        print((message.splitlines() or [""])[0], file=sys.stderr)
    return code


if __name__ == "__main__":
    raise SystemExit(main())
