"""Model-based laws in the experiment file: parsing, defaults, errors naming the file and
the field, and the round trip through the TOML writer."""

from __future__ import annotations

import copy
import tomllib

import pytest

from ilc_cosim.config import builtin_experiment, builtin_toml_text, parse_experiment
from ilc_cosim.config_writer import experiment_toml
from ilc_cosim.exceptions import ConfigError
from ilc_cosim.learning import FixedGains, LearningLaw, ModelBasedUpdate

BASE = tomllib.loads(builtin_toml_text("paper"))
FEEDBACK = {"kp": [400.0, 200.0, 40.0], "kd": [300.0, 150.0, 30.0]}


def with_law(law: dict) -> dict:
    data = copy.deepcopy(BASE)
    data["laws"] = [law]
    return data


def test_defaults_and_modes() -> None:
    newton = parse_experiment(with_law({"type": "newton", "feedback": FEEDBACK})).laws[0]
    assert newton.name == "newton" and newton.mode == "parallel"
    assert newton.model_based.model == "last_trial"
    assert newton.model_based.input_weights == (1e-20,)
    grad = parse_experiment(with_law({"type": "gradient"})).laws[0]
    assert grad.mode == "previous" and grad.model_based.model == "reference"
    assert grad.type_name == "gradient"
    assert parse_experiment(BASE).laws[0].type_name == "pd"


@pytest.mark.parametrize(("law", "match"), [
    ({"type": "newton", "model": "reference"}, r"laws\[0\]\.model: newton .* 'last_trial'"),
    ({"type": "norm_optimal", "step": 1.0}, r"laws\[0\]\.step: only used by the gradient"),
    ({"type": "norm_optimal", "weights": [1.0, -1.0, 1.0]}, r"laws\[0\]\.weights"),
    ({"type": "norm_optimal", "model": "guess"}, r"model: expected one of"),
    ({"type": "gradient", "input_penalty": 1.0}, r"input_penalty: only used by"),
    ({"type": "gradient", "input_weights": 1.0}, r"input_weights: only used by"),
    ({"type": "norm_optimal", "mode": "current"}, r"mode expected 'previous' or 'parallel'"),
    ({"type": "norm_optimal", "lead": 3}, r"unknown key 'lead'"),
    ({"type": "norm_optimal", "kp": 3.0}, r"unknown key 'kp'"),
    ({"type": "norm_optimal", "weights": [1.0, 1.0]}, r"weights needs 1 or 3 values"),
    ({"type": "norm_optimal", "model_parameters": {"m_pl": "heavy"}},
     r"laws\[0\]\.model_parameters\.m_pl: expected a number"),
])
def test_errors_name_the_file_and_the_field(law, match) -> None:
    with pytest.raises(ConfigError, match=match) as info:
        parse_experiment(with_law(law), "exp.toml")
    assert str(info.value).startswith("exp.toml")


def test_law_object_rejects_pd_gains_with_a_model_based_update() -> None:
    with pytest.raises(ConfigError, match="no PD learning gains"):
        LearningLaw("x", FixedGains(1.0, 0.0), mode="previous",
                    model_based=ModelBasedUpdate("gradient"))
    law = LearningLaw("x", FixedGains(0.0, 0.0), mode="previous",
                      model_based=ModelBasedUpdate("gradient"))
    with pytest.raises(ConfigError, match="learner"):
        law.update(*(None,) * 4)  # the master's learner does this update


def test_round_trip_through_the_writer() -> None:
    cfg = builtin_experiment("paper-model-based")
    data = tomllib.loads(experiment_toml(cfg))
    data["laws"].append({"name": "wrong", "type": "norm_optimal", "rate_weights": 0.1,
                         "input_penalty": [1e-9, 1e-9, 1e-9],
                         "model_parameters": {"m_pl": 0.0}, "feedback": FEEDBACK})
    cfg2 = parse_experiment(data)
    again = parse_experiment(tomllib.loads(experiment_toml(cfg2)))
    assert again == cfg2
    assert [law.type_name for law in again.laws] == [
        "pd", "self_learning", "pd", "gradient", "norm_optimal", "newton", "norm_optimal"]
    assert again.laws[-1].model_based.model_parameters == {"m_pl": 0.0}
