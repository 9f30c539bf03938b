"""Experiment configuration: TOML round trip, the shipped paper file, and bad input."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ilc_cosim.config import load_experiment, paper_toml_text, parse_experiment
from ilc_cosim.exceptions import ConfigError
from ilc_cosim.learning import SelfLearningGains
from ilc_cosim.reference import Reference


def paper_dict() -> dict:
    return tomllib.loads(paper_toml_text())


def test_experiment_toml_round_trips() -> None:
    from ilc_cosim.config import builtin_experiment, parse_experiment
    from ilc_cosim.config_writer import experiment_toml

    for name in ("paper", "paper-literal"):
        cfg = builtin_experiment(name)
        text = experiment_toml(cfg, header="h", law_comments={"pd": "why\nand how"})
        back = parse_experiment(tomllib.loads(text), cfg.source)
        assert back == cfg
        assert "# why\n# and how\n[[laws]]" in text


@pytest.mark.parametrize("name", ["paper", "paper-literal"])
def test_paper_experiment_matches_the_paper_and_the_fair_protocol(name: str) -> None:
    from ilc_cosim.config import builtin_experiment

    cfg = builtin_experiment(name)
    assert cfg.iterations == 30
    pd, sl = cfg.laws[:2]
    assert (pd.name, sl.name) == ("pd", "self_learning")
    assert pd.mode == sl.mode == "current"
    if name == "paper-literal":  # the paper as written: at rest, no filter, no limits
        assert len(cfg.laws) == 2 and pd.q_filter is None and sl.q_filter is None
        assert not cfg.plant.align_start and cfg.plant.input_limits is None
    else:  # on the reference, designed DCT Q-filters, torque limits, a third law
        assert cfg.plant.align_start and cfg.plant.input_limits == (300.0, 150.0, 50.0)
        assert pd.q_filter.method == sl.q_filter.method == "dct"
        ilc = cfg.laws[2]
        assert ilc.mode == "parallel" and ilc.lead == 30 and ilc.feedback is not None
    assert isinstance(sl.gains, SelfLearningGains)
    # fair comparison: identical gains at zero error
    n = len(cfg.plant.outputs)
    kp0, kd0 = (np.asarray(v).ravel() for v in _gains_at_zero(sl, n))
    np.testing.assert_allclose(kp0, pd.gains.kp, rtol=1e-15)
    np.testing.assert_allclose(kd0, pd.gains.kd, rtol=1e-15)
    t = np.array([0.0, 1.0, 2.5])
    values, _ = cfg.reference.evaluate(t)
    names = cfg.reference.signal_names
    np.testing.assert_allclose(values[:, names.index("q1")], np.sin(np.pi * t / 6), rtol=1e-15)
    np.testing.assert_allclose(values[:, names.index("q2")], np.sin(t), rtol=1e-15)
    np.testing.assert_allclose(values[:, names.index("q3")], np.pi / 8 * t, rtol=1e-15)
    # the tip starts at x = 2.8 m, y = 0 (the paper's initial position)
    assert values[0, names.index("x")] == pytest.approx(2.8)
    assert values[0, names.index("y")] == pytest.approx(0.0)


def _gains_at_zero(law, n):
    import casadi as ca

    e = ca.SX.sym("e", n)
    kp, kd = law.gains.expressions(e)
    return ca.Function("g", [e], [kp, kd])(np.zeros(n))


def test_reference_rates_are_exact_derivatives() -> None:
    ref = Reference(expressions={"a": "sin(pi*t/6)", "b": "2*a + t**2"})
    t = np.linspace(0, 3, 7)
    values, rates = ref.evaluate(t)
    np.testing.assert_allclose(rates[:, 0], np.pi / 6 * np.cos(np.pi * t / 6), rtol=1e-14)
    np.testing.assert_allclose(rates[:, 1], np.pi / 3 * np.cos(np.pi * t / 6) + 2 * t,
                               rtol=1e-14)


def test_csv_reference(tmp_path: Path) -> None:
    path = tmp_path / "ref.csv"
    t = np.linspace(0, 1, 11)
    path.write_text("t,q\n" + "".join(f"{a},{3 * a}\n" for a in t))
    values, rates = Reference(csv_path=str(path)).evaluate(np.linspace(0, 1, 5))
    np.testing.assert_allclose(values[:, 0], 3 * np.linspace(0, 1, 5), atol=1e-14)
    np.testing.assert_allclose(rates[:, 0], 3.0, atol=1e-12)
    with pytest.raises(ConfigError, match="covers t in"):
        Reference(csv_path=str(path)).evaluate(np.linspace(0, 2, 5))


@pytest.mark.parametrize(
    ("mutate", "match"),
    [
        (lambda d: d.update(colour="red"), "unknown key 'colour'"),
        (lambda d: d["plant"].update(outputz=["q1"]), "plant: unknown key 'outputz'"),
        (lambda d: d["trial"].update(step=0.003), "does not divide"),
        (lambda d: d["trial"].update(duration="ten"), "trial.duration: expected a number"),
        (lambda d: d.update(iterations=2.5), "iterations: expected an integer"),
        (lambda d: d["laws"][0].update(kp=[1.0, -2.0, 3.0]), r"laws\[0\].*kp"),
        (lambda d: d["laws"][1].update(c_d=0.0), r"laws\[1\].*c_d"),
        (lambda d: d["laws"][0].update(type="pid"), "type: expected one of"),
        (lambda d: d["laws"][0].update(kd=[1.0, 2.0]), "1 or 3 values"),
        (lambda d: d["reference"]["signals"].update(q1="sin(t"), "cannot parse"),
        (lambda d: d["reference"]["signals"].update(q1="__import__('os')"), "unsupported"),
        (lambda d: d["reference"]["signals"].update(q1="sin(w*t)"), "unknown name 'w'"),
        (lambda d: d["reference"]["signals"].pop("y"), "no signal for y"),
        (lambda d: d["plant"].update(inputs=["tau1"]), "one input per tracked output"),
        (lambda d: d["laws"][1].update(name="pd"), "unique"),
    ],
)
def test_bad_configuration_names_the_key_and_the_file(tmp_path: Path, mutate, match) -> None:
    import tomli_w_fallback as writer

    data = paper_dict()
    mutate(data)
    path = tmp_path / "bad.toml"
    path.write_text(writer.dumps(data))
    with pytest.raises(ConfigError, match=match) as info:
        load_experiment(path)
    assert str(path) in str(info.value)


def test_unreadable_and_invalid_toml(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="cannot read"):
        load_experiment(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("name = [")
    with pytest.raises(ConfigError, match="invalid TOML"):
        load_experiment(bad)


@settings(max_examples=60, deadline=None)
@given(st.dictionaries(
    st.sampled_from(["kp", "kd", "mode", "lead", "forgetting", "input_limit", "name"]),
    st.one_of(st.integers(-5, 5), st.floats(allow_nan=True), st.text(max_size=5),
              st.lists(st.floats(allow_nan=True), max_size=4), st.booleans()),
    min_size=1,
))
def test_loader_accepts_valid_laws_and_rejects_everything_else_with_config_error(changes) -> None:
    data = paper_dict()
    data["laws"][0].update(changes)
    try:
        cfg = parse_experiment(data, "prop.toml")
    except ConfigError as exc:
        assert "prop.toml" in str(exc)
        return
    law = cfg.laws[0]
    for value in law.gains.kp + law.gains.kd:
        assert math.isfinite(value) and value >= 0
    assert law.mode in ("current", "previous", "both")


def test_array_parameters_survive_the_toml_writer_and_an_empty_array_is_refused() -> None:
    """An FMI 3 array parameter (``name = [numbers]``) is written back as a list (the
    writer once called float() on it: a TypeError that hypothesis found); an empty list
    names the parameter."""
    import tomllib

    from ilc_cosim.config import builtin_toml_text, parse_experiment
    from ilc_cosim.config_writer import experiment_toml

    data = tomllib.loads(builtin_toml_text("paper-literal"))
    data["plant"]["parameters"] = {"m_pl": 0.5, "offsets": [1.0, -2, 3.5]}
    data["plant"]["start"] = {"v0": [0.25, 0.5]}
    cfg = parse_experiment(data, "arrays.toml")
    again = parse_experiment(tomllib.loads(experiment_toml(cfg)), "arrays.toml")
    assert again == cfg
    assert again.plant.parameters["offsets"] == (1.0, -2.0, 3.5)
    data["plant"]["parameters"] = {"m_pl": []}
    with pytest.raises(ConfigError, match=r"plant\.parameters\.m_pl: expected a number or "
                                          r"a non-empty list"):
        parse_experiment(data, "arrays.toml")


@pytest.mark.parametrize("text", ["\U00017000", "a\x7fb", "tab\tquote\"back\\slash\x01",
                                  "Gr\u00fc\u00dfe \u2016T\u2016"])
def test_any_text_survives_the_toml_writer(text: str) -> None:
    """Hypothesis found a name beyond U+FFFF that the writer (json.dumps) wrote as a
    surrogate pair, which tomllib refuses; DEL must be escaped too."""
    import tomllib

    from ilc_cosim.config import builtin_toml_text, parse_experiment
    from ilc_cosim.config_writer import experiment_toml, toml_string

    assert tomllib.loads(f"k = {toml_string(text)}") == {"k": text}
    assert tomllib.loads(f"{toml_string(text)} = 1") == {text: 1}  # as a quoted key
    data = tomllib.loads(builtin_toml_text("paper-literal"))
    data["description"] = text
    data["name"] = "\U00017000"  # a letter beyond U+FFFF: a valid name
    cfg = parse_experiment(data, "names.toml")
    assert parse_experiment(tomllib.loads(experiment_toml(cfg)), "names.toml") == cfg


def test_a_reference_constant_must_be_a_name_expressions_can_use() -> None:
    """Hypothesis found ``"" = 0`` in [reference.constants]: accepted, then written back
    as `` = 0.0``; no expression can use such a constant."""
    import tomllib

    from ilc_cosim.config import builtin_toml_text, parse_experiment

    for bad in ("", "2pi", "link length"):
        data = tomllib.loads(builtin_toml_text("paper-literal"))
        data["reference"]["constants"][bad] = 0
        with pytest.raises(ConfigError, match=rf"constant {bad!r}: expected a name an "
                                              "expression can use"):
            parse_experiment(data, "c.toml")
