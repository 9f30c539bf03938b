"""Hostile experiment files: wrong types, huge arrays, huge files, unknown keys are a
ConfigError before anything runs; property-based: any TOML-like document is either a
valid configuration or a ConfigError, never another exception."""

from __future__ import annotations

import copy
import math
import tomllib
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ilc_cosim.cli import main
from ilc_cosim.config import ExperimentConfig, builtin_toml_text, load_experiment, parse_experiment
from ilc_cosim.config_writer import experiment_toml
from ilc_cosim.exceptions import ConfigError
from ilc_cosim.learning import FixedGains, LearningLaw, QFilter, SelfLearningGains

PAPER = tomllib.loads(builtin_toml_text("paper-literal"))


def _paper() -> dict:
    return copy.deepcopy(PAPER)


@pytest.mark.parametrize(
    ("path", "value", "message"),
    [(("plant", "isolated"), "yes", "plant.isolated: expected true or false"),
     (("plant", "timeout"), -1.0, "plant.timeout: expected a number of seconds > 0"),
     (("plant", "timeout"), math.inf, "plant.timeout: expected a number of seconds > 0"),
     (("plant", "timeout"), "10", "plant.timeout: expected a number"),
     (("plant", "inputs"), ["u"] * 1_000_000, "plant.inputs: expected at most 1000 names"),
     (("plant", "outputs"), 3, "plant.outputs: expected a list of strings"),
     (("trial", "step"), "fast", "trial.step: expected a number"),
     (("iterations", ), 10**9, "iterations: expected an integer in 1..100000"),
     (("plant", "colour"), "red", "unknown key 'colour'")],
)
def test_wrong_values_are_config_errors(path, value, message) -> None:
    data = _paper()
    table = data
    for key in path[:-1]:
        table = table[key]
    table[path[-1]] = value
    with pytest.raises(ConfigError, match=message):
        parse_experiment(data, "x.toml")


def test_isolated_needs_an_fmu_backend() -> None:
    data = _paper()
    data["plant"].update(backend="casadi", isolated=True)
    with pytest.raises(ConfigError, match="only an FMU plant"):
        parse_experiment(data)


def test_isolated_and_timeout_are_read_from_toml(tmp_path) -> None:
    text = builtin_toml_text("paper-literal").replace(
        "align_start = false", "isolated = true\ntimeout = 5")
    path = tmp_path / "iso.toml"
    path.write_text(text)
    cfg = load_experiment(path)
    assert cfg.plant.isolated is True and cfg.plant.timeout == 5.0


def test_a_gain_list_of_a_million_entries_is_refused(tmp_path) -> None:
    path = tmp_path / "huge.toml"
    gains = ", ".join(["1.0"] * 1_000_000)
    path.write_text(builtin_toml_text("paper-literal").replace(
        "kp = [500.0, 200.0, 50.0]", f"kp = [{gains}]"))
    # 5 MB: below the file-size limit, so the list itself is what is refused
    with pytest.raises(ConfigError, match=r"laws\[0\]\.kp: expected at most 1000 values"):
        load_experiment(path)


def test_a_file_over_10_mb_is_refused_via_the_cli(tmp_path, capsys) -> None:
    path = tmp_path / "big.toml"
    path.write_text(builtin_toml_text("paper-literal") + "#" * 10_000_001 + "\n")
    assert main(["run", str(path), "--out", str(tmp_path / "run"), "--quiet"]) == 2
    assert "larger than 10 MB" in capsys.readouterr().err
    assert not (tmp_path / "run").exists()


# -- property-based ---------------------------------------------------------------------

_scalars = st.one_of(
    st.booleans(), st.integers(min_value=-10**20, max_value=10**20),
    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=12),
    st.sampled_from(["robot3r", "fmu", "casadi", "current", "previous", "both", "pd",
                     "self_learning", "q1", "tau1", "sin(t)", ""]),
)
_values = st.recursive(
    _scalars,
    lambda inner: st.one_of(st.lists(inner, max_size=5),
                            st.dictionaries(st.text(max_size=8), inner, max_size=5)),
    max_leaves=12,
)


def _paths(obj, prefix=()):
    yield prefix
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield from _paths(v, (*prefix, k))
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            yield from _paths(v, (*prefix, i))


ALL_PATHS = [p for p in _paths(PAPER) if p]


@st.composite
def _mutated_paper(draw):
    data = _paper()
    for _ in range(draw(st.integers(1, 4))):
        path = draw(st.sampled_from(ALL_PATHS))
        parent = data
        try:
            for key in path[:-1]:
                parent = parent[key]
            action = draw(st.sampled_from(["replace", "delete", "add"]))
            if action == "replace":
                parent[path[-1]] = draw(_values)
            elif action == "delete":
                del parent[path[-1]]
            elif isinstance(parent, dict):
                parent[draw(st.text(max_size=8))] = draw(_values)
        except (KeyError, IndexError, TypeError):
            continue  # an earlier mutation removed or replaced this path
    return data


def _parse_or_config_error(data) -> str:
    """Parse ``data``: a ConfigError, or a configuration that survives a round trip
    through the TOML writer unchanged (so a document that parsed into something else
    than it says fails here). Returns ``"valid"`` or ``"error"``."""
    try:
        cfg = parse_experiment(data, "prop.toml")
    except ConfigError:
        return "error"
    assert isinstance(cfg, ExperimentConfig)
    again = parse_experiment(tomllib.loads(experiment_toml(cfg)), "prop.toml")
    assert again == cfg
    return "valid"


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_mutated_paper())
def test_mutated_paper_config_is_valid_or_config_error(data) -> None:
    _parse_or_config_error(data)


@settings(max_examples=200, deadline=None)
@given(st.dictionaries(st.sampled_from(["name", "plant", "trial", "reference", "laws",
                                        "stop", "iterations", "other"]), _values, max_size=8))
def test_random_document_is_valid_or_config_error(data) -> None:
    _parse_or_config_error(data)


_gain = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=4).map(tuple),
    st.text(max_size=3), st.none(), st.booleans(),
)


@settings(max_examples=300, deadline=None)
@given(kp=_gain, kd=_gain, mode=st.one_of(st.sampled_from(["current", "previous", "both"]),
                                           st.text(max_size=5)),
       lead=st.one_of(st.integers(-3, 3), st.floats()), forgetting=st.floats(),
       limit=st.one_of(st.none(), _gain), cutoff=st.one_of(st.none(), st.floats()),
       order=st.integers(-2, 10))
def test_law_parameters_are_valid_or_config_error(kp, kd, mode, lead, forgetting, limit,
                                                   cutoff, order) -> None:
    try:
        q = QFilter(cutoff=cutoff, order=order) if cutoff is not None else None
        law = LearningLaw(name="p", gains=FixedGains(kp=kp, kd=kd), mode=mode, lead=lead,
                          forgetting=forgetting, q_filter=q, input_limit=limit)
    except ConfigError:
        return
    assert law.mode in ("current", "previous", "both")


@settings(max_examples=200, deadline=None)
@given(st.lists(_gain, min_size=7, max_size=7))
def test_self_learning_gains_are_valid_or_config_error(values) -> None:
    """Accepted exactly when every parameter is a number or a non-empty list of finite
    numbers >= 0 (c_d > 0), and then stored as tuples of those floats."""

    def entries(v):
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            return [v]
        if isinstance(v, tuple) and v and all(
                isinstance(x, (int, float)) and not isinstance(x, bool) for x in v):
            return list(v)
        return None

    expected_ok = all(
        (xs := entries(v)) is not None
        and all(math.isfinite(x) and (x > 0 if i == 5 else x >= 0) for x in xs)
        for i, v in enumerate(values))
    try:
        gains = SelfLearningGains(*values)
    except ConfigError:
        assert not expected_ok, values
        return
    assert expected_ok, values
    for i, name in enumerate(("a_p", "b_p", "c_p", "a_d", "b_d", "c_d", "d_d")):
        assert getattr(gains, name) == tuple(float(x) for x in entries(values[i]))


def test_hypothesis_examples_reach_valid_configs() -> None:
    """The mutation strategy reaches both outcomes: mutated documents that are still valid
    (not only the unmutated paper) and ones that are ConfigErrors."""
    outcomes: dict[str, int] = {"valid": 0, "error": 0, "valid_mutated": 0}

    @settings(max_examples=150, deadline=None, derandomize=True, database=None,
              suppress_health_check=[HealthCheck.too_slow])
    @given(_mutated_paper())
    def collect(data) -> None:
        outcome = _parse_or_config_error(data)
        outcomes[outcome] += 1
        if outcome == "valid" and data != PAPER:
            outcomes["valid_mutated"] += 1

    collect()
    assert outcomes["error"] > 0 and outcomes["valid_mutated"] > 0, outcomes


def test_relative_fmu_path_resolves_next_to_the_file(tmp_path: Path) -> None:
    text = builtin_toml_text("paper-literal").replace('model = "robot3r"', 'fmu = "A.fmu"')
    path = tmp_path / "rel.toml"
    path.write_text(text)
    assert load_experiment(path).plant.fmu == str((tmp_path / "A.fmu").resolve())
