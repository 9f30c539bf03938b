"""Command-line interface: a thin layer over the library.

Exit codes: 0 success; 1 a law diverged (or a check failed); 2 bad input (configuration,
FMU, files, output folders), 3 an FMU failed (verdict ``fmu_error``: an FMI error, a
crash, a hang, ``exit()``), 130 interrupted (Ctrl-C; completed trials are saved). Every
failure is one line on stderr; ``--debug`` adds the traceback. Warnings are printed once
each, as ``warning: ...`` lines (:mod:`ilc_cosim.cli_output`). The arguments and their
conventions (``--out`` is always the directory written, ``--overwrite`` wherever something
would be replaced) are in :mod:`ilc_cosim.cli_parser`. A bare ``ilc-cosim`` prints the
help and exits 0.
"""

from __future__ import annotations

import argparse
import sys
import traceback
from collections.abc import Sequence
from pathlib import Path

from ilc_cosim.cli_output import WarningPrinter, printed_warnings
from ilc_cosim.cli_parser import build_parser
from ilc_cosim.exceptions import ConfigError, FmuFailure, IlcError, RunInterrupted

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT, EXIT_FMU, EXIT_INTERRUPTED = 0, 1, 2, 3, 130

__all__ = ["main"]

#: the warnings of the command being run (printed once each; see cli_output)
_PRINTER = WarningPrinter()


def _refuse_replacing(paths, overwrite: bool) -> None:
    """The one overwrite rule: an existing file among ``paths`` is replaced only with
    ``--overwrite``.

    Raises
    ------
    ConfigError
        Naming the first existing path.
    """
    for path in paths:
        if Path(path).exists() and not overwrite:
            raise ConfigError(f"{path}: exists; pass --overwrite to replace it")


def _deprecated(old: str, new: str) -> None:
    print(f"warning: {old} is deprecated; use {new}", file=sys.stderr)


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

        try:
            output = OutputConfig(args.store) if args.store else cfg.output
        except ConfigError as exc:
            raise ConfigError(f"--store {args.store!r}: {exc}") from None
        try:
            cfg = dataclasses.replace(
                cfg, iterations=cfg.iterations if args.iterations is None else args.iterations,
                output=output)
        except ConfigError as exc:
            raise ConfigError(f"--iterations {args.iterations}: {exc}") from None
    report_dir = Path(args.report_dir) if args.report_dir else Path("reports") / cfg.name
    if not args.no_report and not args.resume:
        _refuse_replacing([report_dir / "report.html", report_dir / "report.pdf"],
                          args.overwrite)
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
    _PRINTER.flush()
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
    _refuse_replacing([out / "analysis.json"], args.overwrite)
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
    _refuse_replacing([out / "bandwidth.json", out / "bandwidth.png"], args.overwrite)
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
    _refuse_replacing([out / "claim.json"], args.overwrite)
    _claim_into(cfg, out, args.quiet, args.trials)
    return EXIT_OK


def _cmd_design(args: argparse.Namespace) -> int:
    from ilc_cosim.analysis.design import design_experiment
    from ilc_cosim.atomic import atomic_write_text

    cfg = _experiment(args.experiment)
    toml_out = args.toml_out
    if args.out and args.out.endswith(".toml") and toml_out is None:
        _deprecated("design --out FILE.toml", "--toml-out FILE.toml (--out is a directory)")
        toml_out = args.out
        args.out = None
    out = Path(toml_out) if toml_out else Path(args.out or ".") / f"{cfg.name}-designed.toml"
    _refuse_replacing([out], args.overwrite)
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

    fmu_out = args.fmu_out
    if args.fmu_out_deprecated:
        _deprecated("build-fmu --out", "--fmu-out")
        fmu_out = fmu_out or args.fmu_out_deprecated
    if fmu_out:
        _refuse_replacing([fmu_out], args.overwrite)
        path = export_fmu(
            load_builtin_model(args.model), Path(fmu_out), fmi_version=args.fmi_version,
            n_substeps=args.n_substeps,
        )
    else:
        path = ensure_fmu(args.model, fmi_version=args.fmi_version, n_substeps=args.n_substeps)
    print(path)
    return 0


def _cmd_init(args: argparse.Namespace) -> int:
    import tomllib

    from ilc_cosim.atomic import atomic_write_text
    from ilc_cosim.config import parse_experiment

    path = Path(args.file)
    _refuse_replacing([path], args.overwrite)
    text = _init_text(path.stem)
    parse_experiment(tomllib.loads(text), str(path))  # the template is a valid experiment
    atomic_write_text(path, text)
    print(f"experiment {path.stem!r} written to {path}; run it with: ilc-cosim run {path}")
    return 0


def _init_text(name: str) -> str:
    """The paper experiment as a template named ``name``: a neutral header and
    description, no comment that states a result (the analysis of an edited file may
    say otherwise); the inline comments that say what a key is stay."""
    import re

    from ilc_cosim.config import paper_toml_text
    from ilc_cosim.config_writer import toml_string

    lines = [line for line in paper_toml_text().splitlines() if not line.lstrip()
             .startswith("#")]
    text = "\n".join(lines) + "\n"
    text = re.sub(r'(?m)^name = ".*"$', lambda _: f"name = {toml_string(name)}", text, count=1)
    text = re.sub(r'(?m)^description = ".*"$', lambda _: (
        f"description = {toml_string(f'experiment {name}, started from the paper template')}"),
        text, count=1)
    text = re.sub(r"\s*\(peak need [^)]*\)", "", text)
    header = (f"# Experiment {name!r}, written by `ilc-cosim init` from the paper's template\n"
              "# (the 3R arm, the paper's two PD-type laws and a parallel ILC law). Edit it,\n"
              f"# then check it with `ilc-cosim analyze {name}.toml` and run it with\n"
              f"# `ilc-cosim run {name}.toml`; results go to runs/{name} and reports/{name}.\n")
    return header + text


def _cmd_report(args: argparse.Namespace) -> int:
    from ilc_cosim.report import write_report, write_sweep_report
    from ilc_cosim.results.run_store import load_run

    names = [f"report.{f}" for f in args.format]
    if (Path(args.run_dir) / "index.json").is_file():  # a sweep directory
        out = Path(args.out) if args.out else Path(args.run_dir)
        _refuse_replacing([out / n for n in names], args.overwrite)
        for path in write_sweep_report(args.run_dir, formats=tuple(args.format), out_dir=out):
            print(f"report written to {path}")
        return 0
    run = load_run(args.run_dir)
    out = Path(args.out) if args.out else Path("reports") / run.info["name"]
    _refuse_replacing([out / n for n in names], args.overwrite)
    for path in write_report(run, out, formats=tuple(args.format)):
        print(f"report written to {path}")
    return 0


def _cmd_baseline(args: argparse.Namespace) -> int:
    from ilc_cosim.results.regression import baseline_main_check, baseline_main_save

    if args.action == "save":
        return baseline_main_save(args.run_dir, args.baseline_dir, args.rtol, args.atol,
                                  overwrite=args.overwrite)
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
        _refuse_replacing([out / "comparison.csv", out / "comparison.png"], args.overwrite)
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
    png_out = args.png_out
    if args.out and args.out.endswith(".png") and png_out is None:
        _deprecated("plot --out FILE.png", "--png-out FILE.png (--out is a directory)")
        png_out, args.out = args.out, None
    out = Path(png_out) if png_out else Path(args.out or ".") / (
        f"{run.info['name']}_{args.field + '_' if args.field else ''}{args.signal}"
        f"_it{args.iteration}.png")
    _refuse_replacing([out], args.overwrite)
    try:
        path = signal_figure(run, args.iteration, args.signal, out,
                             laws=args.law or None, field=args.field)
    except KeyError as exc:
        raise ConfigError(str(exc).strip("\"'")) from None
    print(f"figure written to {path}")
    return 0


_COMMANDS = {"run": _cmd_run, "bandwidth": _cmd_bandwidth, "claim": _cmd_claim,
             "analyze": _cmd_analyze,
             "design": _cmd_design, "build-fmu": _cmd_build_fmu, "init": _cmd_init,
             "report": _cmd_report, "baseline": _cmd_baseline, "show": _cmd_show,
             "compare": _cmd_compare, "plot": _cmd_plot, "sweep": _cmd_sweep}


def _parser() -> argparse.ArgumentParser:
    return build_parser(_COMMANDS)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI with ``argv`` (default ``sys.argv[1:]``); return the exit code.

    0 success (also a bare call, which prints the help), 1 a law diverged / a check
    failed, 2 bad input, 3 an FMU failed, 130 interrupted; an error is one line on stderr
    (``--debug``: with its traceback); each warning is one ``warning: ...`` line, once.
    """
    parser = _parser()
    args = parser.parse_args(argv)
    if getattr(args, "func", None) is None:  # a bare `ilc-cosim`: what can it do
        parser.print_help()
        return EXIT_OK
    global _PRINTER
    _PRINTER = WarningPrinter()  # each warning once per command, not once per process
    with printed_warnings(_PRINTER):
        return _dispatch(args)


def _dispatch(args: argparse.Namespace) -> int:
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
