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

from ilc_cosim.exceptions import ConfigError, FmuFailure, IlcError, RunInterrupted

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT, EXIT_FMU, EXIT_INTERRUPTED = 0, 1, 2, 3, 130

__all__ = ["main"]


def _cmd_run(args: argparse.Namespace) -> int:
    from ilc_cosim.master.experiment import run_experiment
    from ilc_cosim.results.run_store import RunStore

    if args.resume:
        if args.experiment or args.out or args.overwrite or args.store:
            raise ConfigError("--resume RUN_DIR continues that run: give no experiment, "
                              "--out, --overwrite or --store with it")
        out = Path(args.resume)
        store = RunStore(out, resume=True)
        cfg = store.experiment()
    else:
        cfg = _with_analysis_options(_experiment(args.experiment), args)
        out = Path(args.out) if args.out else Path("runs") / cfg.name
        store = None
    if args.iterations is not None or args.store:
        import dataclasses

        from ilc_cosim.config import OutputConfig

        cfg = dataclasses.replace(
            cfg, iterations=cfg.iterations if args.iterations is None else args.iterations,
            output=OutputConfig(args.store) if args.store else cfg.output)
    report_dir = Path(args.report_dir) if args.report_dir else Path("reports") / cfg.name
    if store is None:
        _preflight(cfg, out, args.overwrite, () if args.no_report else (report_dir,))
    try:
        with store or RunStore(out, overwrite=args.overwrite) as sink:
            progress = sink.progress(cfg) if args.resume else None
            result = run_experiment(cfg, quiet=args.quiet, sink=sink, resume=progress)
    except RunInterrupted as stop:
        kept = "" if stop.result is None else " (" + ", ".join(
            f"{lr.law.name} {len(lr.metrics)}" for lr in stop.result.laws) + ")"
        print(f"interrupted: completed trials saved to {out}{kept}; continue with "
              f"ilc-cosim run --resume {out}", file=sys.stderr)
        return EXIT_INTERRUPTED
    print(f"run written to {out}")
    if not args.no_analysis:
        _analyze_into(cfg, out, result)
    for lr in result.laws:
        m = lr.metrics[-1]
        errs = ", ".join(f"{k} {v:.3e}" for k, v in m.max_abs_error.items())
        print(f"  {lr.law.name}: {lr.verdict.status} after {lr.verdict.iterations} trials; "
              f"final max|e|: {errs}")
    if args.claim:
        _claim_into(cfg, out, args.quiet)
    if not args.no_report:
        from ilc_cosim.report import write_report
        from ilc_cosim.results.run_data import load_run

        written = write_report(load_run(out), report_dir, formats=("html", "pdf"))
        for path in written:
            print(f"report written to {path}")
    failed = [lr for lr in result.laws if lr.verdict.status == "fmu_error"]
    if failed:
        print(f"error: law {failed[0].law.name!r}: FMU failure: {failed[0].verdict.reason}",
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


def _with_analysis_options(cfg, args: argparse.Namespace):
    """``cfg`` with the ``[analysis]`` settings given on the command line."""
    import dataclasses

    from ilc_cosim.config import AnalysisConfig

    given = {k: getattr(args, k) for k in ("horizon", "method", "eps", "seed")
             if getattr(args, k, None) is not None}
    if getattr(args, "operating_point", None) is not None:
        given["operating_point"] = tuple(args.operating_point)
    if getattr(args, "no_check", False):
        given["check"] = False
    if not given:
        return cfg
    analysis: AnalysisConfig = dataclasses.replace(cfg.analysis, **given)
    return dataclasses.replace(cfg, analysis=analysis)


def _analysis_options(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("identification of a third-party FMU (overrides [analysis])")
    g.add_argument("--horizon", type=int, help="steps identified (default 300)")
    g.add_argument("--method", choices=("auto", "batched", "state", "pulse"),
                   help="identification method (default auto)")
    g.add_argument("--operating-point", type=float, nargs="+", metavar="U",
                   help="constant input to identify about, one value per input")
    g.add_argument("--eps", type=float, help="pulse amplitude")
    g.add_argument("--seed", type=int, help="seed of the random check input")
    g.add_argument("--no-check", action="store_true",
                   help="skip the error estimate against a random input")


def _analyze_into(cfg, out: Path, result=None) -> list:
    from ilc_cosim.analysis import analyze_experiment, format_table, write_analysis

    along, predictions = None, None
    if result is not None and cfg.plant.model is not None:
        from ilc_cosim.results.run_data import load_run

        run = load_run(out)
        # self-learning laws are also analysed along their first trial (always stored)
        along = {}
        for lr in result.laws:
            if lr.metrics and 1 in run.kept_iterations(lr.law.name):
                first = run.trial(lr.law.name, 1)
                along[lr.law.name] = (first.e, first.de)
        from ilc_cosim.analysis import linearise_experiment

        le = linearise_experiment(cfg)  # once, for the verdicts and the predictions
        predictions = _predictions(cfg, result, le)
        reports = analyze_experiment(cfg, along=along, linearised=le)
    else:
        reports = analyze_experiment(cfg)
    path = write_analysis(reports, out, predictions=predictions)
    print(format_table(reports))
    print(f"analysis written to {path}")
    return reports


def _predictions(cfg, result, le) -> dict:
    """Predicted input changes per law: the first change (one co-simulated trial)
    propagated by the law's learning map over the trials the run made."""
    from ilc_cosim.analysis.prediction import first_input_change, predicted_input_changes

    out = {}
    for lr in result.laws:
        if len(lr.metrics) < 2 or lr.law.model_based is not None:  # no learning map
            continue
        first = first_input_change(cfg, lr.law)
        out[lr.law.name] = predicted_input_changes(le, lr.law, first,
                                                   len(lr.metrics)).tolist()
    return out


def _cmd_analyze(args: argparse.Namespace) -> int:
    cfg = _with_analysis_options(_experiment(args.experiment), args)
    out = Path(args.out) if args.out else Path("runs") / cfg.name
    out.mkdir(parents=True, exist_ok=True)
    reports = _analyze_into(cfg, out)
    if args.strict and not all(r.converges for r in reports):
        bad = [r.law for r in reports if not r.converges]
        print(f"error: convergence not guaranteed for {', '.join(bad)}", file=sys.stderr)
        return 1
    return 0


def _claim_into(cfg, out: Path, quiet: bool, trials: int = 100) -> None:
    import json

    from ilc_cosim.atomic import atomic_write_text
    from ilc_cosim.sweep.claim import claim_study, format_claim

    if not quiet:
        print("judging the paper's claim (protocols a, b, c; about a minute) ...",
              file=sys.stderr)
    study = claim_study(cfg, trials=trials)
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "claim.json", json.dumps(study.to_dict(), indent=1) + "\n")
    print(format_claim(study))
    print(f"claim table written to {out / 'claim.json'}")


def _cmd_bandwidth(args: argparse.Namespace) -> int:
    import json

    from ilc_cosim.atomic import atomic_write_text
    from ilc_cosim.report.bandwidth_figure import bandwidth_figure
    from ilc_cosim.sweep.bandwidth import bandwidth_study

    cfg = _experiment(args.experiment)
    out = Path(args.out) if args.out else Path("runs") / cfg.name
    out.mkdir(parents=True, exist_ok=True)
    study = bandwidth_study(cfg, args.law, args.cutoffs, trials=args.trials)
    atomic_write_text(out / "bandwidth.json", json.dumps(study, indent=1) + "\n")
    bandwidth_figure(study, out / "bandwidth.png")
    print(f"{'method':9} {'f_c (Hz)':>9} {'predicted':>10} {'observed':>9} "
          f"{'final max|e|':>13} {'best':>10}")
    for r in study["rows"]:
        print(f"{r['method']:9} {r['cutoff']:9.3g} {r['predicted_rate']:10.5f} "
              f"{r['late_rate']:9.5f} {r['final_error']:13.3e} {r['best_error']:10.3e}")
    print(f"bandwidth study written to {out / 'bandwidth.json'} and {out / 'bandwidth.png'}")
    return EXIT_OK


def _cmd_claim(args: argparse.Namespace) -> int:
    cfg = _experiment(args.experiment)
    out = Path(args.out) if args.out else Path("runs") / cfg.name
    _claim_into(cfg, out, args.quiet, args.trials)
    return EXIT_OK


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


def _cmd_show(args: argparse.Namespace) -> int:
    """``ilc-cosim show RUN_DIR``: what ran, verdicts, final errors, warnings."""
    from ilc_cosim.results.inspect import format_summary, summarize_run

    print(format_summary(summarize_run(args.run_dir)))
    return 0


def _cmd_compare(args: argparse.Namespace) -> int:
    """``ilc-cosim compare RUN_A RUN_B [--out DIR]``: final errors side by side; with
    ``--out`` also the error curves of both (comparison.png) and the table (CSV)."""
    from ilc_cosim.results.inspect import compare_runs, format_comparison

    comparison = compare_runs(args.run_a, args.run_b)
    print(format_comparison(comparison))
    if args.out:
        from ilc_cosim.atomic import atomic_write_text
        from ilc_cosim.report.inspect_figures import comparison_figure

        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        rows = ["law_a,law_b,signal,unit,a_final_max_abs_error,b_final_max_abs_error,better"]
        rows += [f"{r.law_a},{r.law_b},{r.signal},{r.unit},{r.a!r},{r.b!r},{r.better}"
                 for r in comparison.rows]
        atomic_write_text(out / "comparison.csv", "\n".join(rows) + "\n")
        png = comparison_figure(comparison, args.run_a, args.run_b, out / "comparison.png")
        print(f"comparison written to {out / 'comparison.csv'} and {png}")
    return 0


def _cmd_plot(args: argparse.Namespace) -> int:
    """``ilc-cosim plot RUN_DIR --iteration K --signal q1 [--out FILE]``."""
    from ilc_cosim.report.inspect_figures import signal_figure
    from ilc_cosim.results.run_data import load_run

    run = load_run(args.run_dir)
    out = Path(args.out) if args.out else Path(
        f"{run.info['name']}_{args.field + '_' if args.field else ''}{args.signal}"
        f"_it{args.iteration}.png")
    try:
        path = signal_figure(run, args.iteration, args.signal, out,
                             laws=args.law or None, field=args.field)
    except KeyError as exc:
        raise ConfigError(str(exc).strip("\"'")) from None
    print(f"figure written to {path}")
    return 0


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
                     help="skip the convergence analysis (for an FMU: its identification)")
    run.add_argument("--iterations", type=int,
                     help="override the number of iterations (with --resume: the new total)")
    run.add_argument("--overwrite", action="store_true", help="replace an existing run")
    run.add_argument("--resume", metavar="RUN_DIR",
                     help="continue an interrupted or finished run from its last complete trial")
    run.add_argument("--store", help='which trials keep full signals: "all", "every:N", '
                     '"milestones" (overrides [output] store)')
    run.add_argument("--quiet", action="store_true", help="no progress bar")
    run.add_argument("--claim", action="store_true",
                     help="also judge the paper's claim (fixed vs self-learning law, three "
                          "protocols; about a minute) into claim.json and the report")
    _analysis_options(run)
    run.set_defaults(func=_cmd_run)

    bandwidth = add_parser(
        "bandwidth", help="the Q-filter trade-off of one law: predicted and observed rate "
                          "and error over a range of cut-offs, for both filter methods")
    bandwidth.add_argument("experiment", nargs="?",
                           help="experiment TOML file or built-in name (default: paper)")
    bandwidth.add_argument("--law", default="pd", help="the law to study (default pd)")
    bandwidth.add_argument("--cutoffs", type=float, nargs="+",
                           default=[0.5, 1.0, 2.0, 4.0, 8.0, 20.0, 50.0],
                           help="Q-filter cut-offs, Hz")
    bandwidth.add_argument("--trials", type=int, default=150,
                           help="trials of each co-simulation (default 150)")
    bandwidth.add_argument("--out", help="directory for bandwidth.json/.png "
                                         "(default: runs/<name>)")
    bandwidth.set_defaults(func=_cmd_bandwidth)

    claim = add_parser("claim", help="judge the paper's claim: is self-learning PD-ILC "
                                     "faster and more accurate than fixed-gain PD-ILC?")
    claim.add_argument("experiment", nargs="?",
                       help="experiment TOML file or built-in name (default: paper)")
    claim.add_argument("--out", help="run directory for claim.json (default: runs/<name>)")
    claim.add_argument("--trials", type=int, default=100,
                       help="trials per run (>= 30; default 100)")
    claim.add_argument("--quiet", action="store_true", help="no progress message")
    claim.set_defaults(func=_cmd_claim)

    analyze = add_parser("analyze", help="convergence analysis of an experiment's laws")
    analyze.add_argument("experiment", nargs="?",
                         help="experiment TOML file or built-in name (default: paper)")
    analyze.add_argument("--out", help="run directory for analysis.json (default: runs/<name>)")
    analyze.add_argument("--strict", action="store_true",
                         help="exit 1 unless every law is guaranteed to converge")
    _analysis_options(analyze)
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

    show = add_parser("show", help="what a run directory holds: verdicts, errors, warnings")
    show.add_argument("run_dir")
    show.set_defaults(func=_cmd_show)

    compare = add_parser("compare", help="compare the final errors of two runs")
    compare.add_argument("run_a")
    compare.add_argument("run_b")
    compare.add_argument("--out", help="write comparison.png and comparison.csv here")
    compare.set_defaults(func=_cmd_compare)

    plot = add_parser("plot", help="plot one signal of one trial of a run")
    plot.add_argument("run_dir")
    plot.add_argument("--iteration", type=int, required=True, help="trial number (1-based)")
    plot.add_argument("--signal", required=True, help="output or input name, e.g. q1, tau1")
    plot.add_argument("--field", choices=("y", "u", "u_ff", "e", "de", "kp", "kd"),
                      help="recorded array (default: y for an output, u for an input)")
    plot.add_argument("--law", action="append", help="only this law (repeatable)")
    plot.add_argument("--out", help="PNG file (default: <name>_<signal>_it<K>.png)")
    plot.set_defaults(func=_cmd_plot)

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
