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


def test_update_defaults_and_validation_one_by_one() -> None:
    """ModelBasedUpdate alone: its defaults, every check, and its plain-data view."""
    import dataclasses

    no = ModelBasedUpdate("norm_optimal")
    assert (no.model, no.weights, no.input_weights, no.rate_weights, no.input_penalty,
            no.step, no.model_parameters, no.identification) == (
        "reference", (1.0,), (1e-14,), None, None, None, {}, "auto")
    assert ModelBasedUpdate("newton").input_weights == (1e-20,)
    assert ModelBasedUpdate("gradient").input_weights == (0.0,)
    with pytest.raises(dataclasses.FrozenInstanceError):
        no.kind = "gradient"
    ok = ModelBasedUpdate("norm_optimal", rate_weights=0.0, input_penalty=[0.0, 1.0],
                          model_parameters={"m_pl": 2})
    assert ok.rate_weights == (0.0,) and ok.input_penalty == (0.0, 1.0)
    assert ok.model_parameters == {"m_pl": 2.0} and type(ok.model_parameters["m_pl"]) is float
    assert ModelBasedUpdate("gradient", step=0.5).step == 0.5
    for kwargs, match in (
            ({"kind": "lqr"}, "type: expected one of"),
            ({"kind": "newton", "model": "reference"}, "needs model = 'last_trial'"),
            ({"weights": 0.0}, r"weights: expected values > 0"),
            ({"rate_weights": -1.0}, r"rate_weights: expected values >= 0"),
            ({"input_penalty": -1.0}, r"input_penalty: expected values >= 0"),
            ({"kind": "gradient", "input_weights": 1.0}, "input_weights: only used by"),
            ({"kind": "gradient", "input_penalty": 1.0}, "input_penalty: only used by"),
            ({"kind": "gradient", "step": 0.0}, r"step: expected a number > 0"),
            ({"kind": "gradient", "step": True}, r"step: expected a number > 0"),
            ({"kind": "gradient", "step": float("inf")}, r"step: expected a number > 0"),
            ({"step": 1.0}, "step: only used by the gradient law"),
            ({"identification": "guess"}, "identification: expected one of"),
            ({"model_parameters": {"m": True}}, r"model_parameters\.m: expected a finite"),
            ({"model_parameters": {"m": float("nan")}}, r"model_parameters\.m: expected"),
            ({"model_parameters": {"m": "1"}}, r"model_parameters\.m: expected")):
        args = {"kind": "norm_optimal", **kwargs}
        with pytest.raises(ConfigError, match=match):
            ModelBasedUpdate(**args)


def test_update_as_dict() -> None:
    grad = ModelBasedUpdate("gradient", step=0.25, rate_weights=[0.5])
    assert grad.as_dict() == {"kind": "gradient", "model": "reference", "weights": [1.0],
                              "rate_weights": [0.5], "step": 0.25}
    ident = ModelBasedUpdate("norm_optimal", model="identified", input_penalty=1.0,
                             model_parameters={"m_pl": 1.0}, identification="state")
    assert ident.as_dict() == {"kind": "norm_optimal", "model": "identified",
                               "weights": [1.0], "input_weights": [1e-14],
                               "input_penalty": [1.0], "model_parameters": {"m_pl": 1.0},
                               "identification": "state"}
    assert hash(ident) == hash(ModelBasedUpdate(
        "norm_optimal", model="identified", input_penalty=1.0,
        model_parameters={"m_pl": 1.0}, identification="state"))
