"""The command line explains itself: help for every argument, --version, help on a bare
call, flags named in their errors, one overwrite rule, warnings printed once without
internal source lines, plain progress lines when stderr is not a terminal."""

from __future__ import annotations

import argparse
from pathlib import Path

import pytest

from ilc_cosim.cli import _parser, main
from ilc_cosim.config import builtin_toml_text, load_experiment


def _subparsers(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return dict(action.choices)
    return {}


def test_every_argument_of_every_command_has_help() -> None:
    parser = _parser()
    commands = _subparsers(parser)
    assert sorted(commands) == ["analyze", "bandwidth", "baseline", "build-fmu", "claim",
                                "compare", "design", "init", "plot", "report", "run", "show",
                                "sweep"]
    missing = []
    for name, p in [("ilc-cosim", parser), *commands.items()]:
        for action in p._actions:
            if isinstance(action, argparse._SubParsersAction):
                missing += [f"{name} {c}" for c in action.choices
                            if not any(a.dest == c and a.help for a in action._choices_actions)]
                continue
            if not action.help or action.help == argparse.SUPPRESS:
                missing.append(f"{name} {action.option_strings or action.dest}")
        if not p.description and name != "ilc-cosim":
            missing.append(f"{name} (description)")
    assert not missing, f"arguments without help: {missing}"


def test_version_and_a_bare_call_print_and_exit_0(capsys) -> None:
    with pytest.raises(SystemExit) as info:
        main(["--version"])
    assert info.value.code == 0
    assert capsys.readouterr().out.startswith("ilc-cosim ")
    assert main([]) == 0  # no command: the help, not an error
    out = capsys.readouterr().out
    assert out.startswith("usage: ilc-cosim") and "run" in out and "Exit codes" in out


def test_a_bad_flag_value_names_the_flag_not_the_file(capsys) -> None:
    with pytest.raises(SystemExit) as info:
        main(["run", "--iterations", "0"])
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert "--iterations" in err and "expected an integer >= 1, got 0" in err
    assert "paper.toml" not in err
    assert main(["run", "--store", "every:x", "--out", "/nonexistent/x", "--no-report"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: --store 'every:x':") and "paper.toml" not in err


@pytest.fixture(scope="module")
def literal_run(tmp_path_factory) -> tuple[Path, str, str]:
    """`ilc-cosim run` of the literal paper experiment (2 laws, both warned that the arm
    does not start on the reference), short, with the report; its stdout and stderr."""
    import contextlib
    import io

    root = tmp_path_factory.mktemp("cli")
    exp = root / "lit.toml"
    exp.write_text(builtin_toml_text("paper-literal").replace("duration = 10.0",
                                                              "duration = 0.3"))
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(["run", str(exp), "--out", str(root / "run"), "--report-dir",
                     str(root / "rep"), "--iterations", "3", "--no-analysis"])
    assert code == 0, err.getvalue()
    return root, out.getvalue(), err.getvalue()


def test_each_warning_is_printed_once_without_source_lines(literal_run) -> None:
    _, _, err = literal_run
    warned = [line for line in err.splitlines() if line.startswith("warning:")]
    assert len(warned) == 1, warned  # one InitialConditionWarning for both laws
    assert warned[0].startswith("warning: laws 'pd', 'self_learning': the plant does not "
                                "start on the reference")
    assert warned[0].endswith("[InitialConditionWarning]")
    assert ".py:" not in err and "self._run_law" not in err  # no internal source line


def test_progress_off_a_terminal_is_one_plain_line_per_law(literal_run) -> None:
    _, _, err = literal_run
    assert "\r" not in err
    lines = err.splitlines()
    assert any(line.startswith("pd: 3 of 3 trials, max|e| ") for line in lines)
    assert any(line.startswith("self_learning: 3 of 3 trials") for line in lines)


def test_writers_replace_only_with_overwrite(literal_run, capsys) -> None:
    root, _, _ = literal_run
    rep = root / "rep"
    before = (rep / "report.html").stat().st_mtime_ns
    assert main(["report", str(root / "run"), "--out", str(rep), "--format", "html"]) == 2
    assert "report.html: exists; pass --overwrite" in capsys.readouterr().err
    assert (rep / "report.html").stat().st_mtime_ns == before
    assert main(["report", str(root / "run"), "--out", str(rep), "--format", "html",
                 "--overwrite"]) == 0
    fmu = root / "taken.fmu"
    fmu.write_bytes(b"not built over")
    assert main(["build-fmu", "--fmu-out", str(fmu)]) == 2  # refused before building
    assert fmu.read_bytes() == b"not built over"
    png = root / "q1.png"
    png.write_bytes(b"x")
    assert main(["plot", str(root / "run"), "--iteration", "1", "--signal", "q1",
                 "--png-out", str(png)]) == 2
    assert main(["plot", str(root / "run"), "--iteration", "1", "--signal", "q1",
                 "--out", str(root / "plots")]) == 0
    assert (root / "plots" / "paper-literal_q1_it1.png").stat().st_size > 1000


def test_init_names_the_experiment_after_the_file(tmp_path: Path, capsys) -> None:
    path = tmp_path / "my_arm.toml"
    assert main(["init", str(path)]) == 0
    cfg = load_experiment(path)
    assert cfg.name == "my_arm"  # runs/my_arm, not the example's runs/paper
    assert cfg.description == "experiment my_arm, started from the paper template"
    text = path.read_text()
    comments = [line for line in text.splitlines() if line.startswith("#")]
    assert len(comments) == 4 and all("my_arm" in c or "template" in c or "ILC" in c
                                      or "reports/" in c for c in comments)
    # no claim about the laws' behaviour that the analysis of an edited file may contradict
    for word in ("contract", "designed", "lead", "converg"):
        assert word not in " ".join(comments).lower(), word
    assert "peak need" not in text
