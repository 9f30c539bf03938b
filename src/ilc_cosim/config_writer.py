"""Write an :class:`~ilc_cosim.config.ExperimentConfig` back as a TOML experiment file.

The inverse of :func:`~ilc_cosim.config.parse_experiment` for everything it reads:
``parse_experiment(tomllib.loads(experiment_toml(cfg)))`` equals ``cfg`` (tested). Comments
can be attached to the file head and to each law (the design command says there why it
chose what it chose).
"""

from __future__ import annotations

import math
from collections.abc import Mapping

from ilc_cosim.config import ExperimentConfig, PlantConfig
from ilc_cosim.learning import FixedGains, LearningLaw, SelfLearningGains

__all__ = ["experiment_toml", "toml_string"]


_ESCAPES = {'"': '\\"', "\\": "\\\\", "\b": "\\b", "\t": "\\t", "\n": "\\n", "\f": "\\f",
            "\r": "\\r"}


def toml_string(text: str) -> str:
    """``text`` as a TOML basic string. Not ``json.dumps``: JSON writes a character
    beyond U+FFFF as a surrogate pair (``\\ud81c\\udc00``), which TOML refuses, and
    leaves DEL (U+007F) raw, which TOML requires escaped."""
    out = []
    for ch in text:
        if ch in _ESCAPES:
            out.append(_ESCAPES[ch])
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:
            out.append(f"\\u{ord(ch):04X}")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


def _value(v: object) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return toml_string(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    raise TypeError(f"experiment_toml: cannot write {type(v).__name__} {v!r}")


def _number_or_array(v: object) -> str:
    """A parameter or start value: a number, or an FMI 3 array as a list of numbers."""
    if isinstance(v, (list, tuple)):
        return _value([float(x) for x in v])
    return _value(float(v))


def _key(name: str) -> str:
    """A TOML key: bare when it can be (``q1``), quoted otherwise (``"arm.q1"``)."""
    bare = name.replace("_", "a").replace("-", "a")
    return name if bare.isalnum() and bare.isascii() else toml_string(name)


def _comment(text: str | None) -> list[str]:
    return [f"# {line}".rstrip() for line in text.splitlines()] if text else []


def _plant(p: PlantConfig) -> list[str]:
    out = ["[plant]"]
    if p.fmu is not None:
        out.append(f"fmu = {_value(p.fmu)}")
    elif p.ssp is not None:
        out += [f"ssp = {_value(p.ssp)}", f"master = {_value(p.master)}"]
    else:
        out += [f"model = {_value(p.model)}", f"backend = {_value(p.backend)}",
                f"fmi_version = {p.fmi_version}", f"n_substeps = {p.n_substeps}"]
    for key in ("inputs", "outputs", "velocities", "monitor"):
        out.append(f"{key} = {_value(list(getattr(p, key)))}")
    out.append(f"align_start = {_value(p.align_start)}")
    if p.start_variables:
        out.append(f"start_variables = {_value(list(p.start_variables))}")
    if p.isolated:
        out += ["isolated = true", f"timeout = {_value(float(p.timeout))}"]
    if p.input_limits is not None:
        out.append(f"input_limits = {_value(list(p.input_limits))}")
    for name in ("parameters", "start"):
        table: Mapping[str, float] = getattr(p, name)
        if table:
            out += ["", f"[plant.{name}]"] + [f"{_key(k)} = {_number_or_array(v)}"
                                              for k, v in table.items()]
    return out


def _model_based(law: LearningLaw) -> tuple[str, list[str]]:
    spec = law.model_based
    out = [f"model = {_value(spec.model)}"]
    for key in ("weights", "rate_weights", "input_weights", "input_penalty"):
        if getattr(spec, key) is not None and not (key == "input_weights"
                                                   and spec.kind == "gradient"):
            out.append(f"{key} = {_value(list(getattr(spec, key)))}")
    if spec.step is not None:
        out.append(f"step = {_value(float(spec.step))}")
    if spec.identification != "auto":
        out.append(f"identification = {_value(spec.identification)}")
    return spec.kind, out


def _gains(law: LearningLaw) -> tuple[str, list[str]]:
    if law.model_based is not None:
        return _model_based(law)
    g = law.gains
    if isinstance(g, FixedGains):
        return "pd", [f"kp = {_value(list(g.kp))}", f"kd = {_value(list(g.kd))}"]
    if isinstance(g, SelfLearningGains):
        keys = ("a_p", "b_p", "c_p", "a_d", "b_d", "c_d", "d_d")
        return "self_learning", [f"{k} = {_value(list(getattr(g, k)))}" for k in keys]
    raise TypeError(f"experiment_toml: unknown gains {type(g).__name__}")


def _law(law: LearningLaw, comment: str | None) -> list[str]:
    kind, gains = _gains(law)
    out = [""] + _comment(comment) + ["[[laws]]", f"name = {_value(law.name)}",
                                      f"type = {_value(kind)}", f"mode = {_value(law.mode)}"]
    out += gains
    if law.lead:
        out.append(f"lead = {law.lead}")
    if law.forgetting:
        out.append(f"forgetting = {_value(float(law.forgetting))}")
    if law.input_limit is not None:
        out.append(f"input_limit = {_value(list(law.input_limit))}")
    if law.feedback is not None:
        out += ["[laws.feedback]", f"kp = {_value(list(law.feedback.kp))}",
                f"kd = {_value(list(law.feedback.kd))}"]
    if law.q_filter is not None:
        q = law.q_filter
        out += ["[laws.q_filter]", f"cutoff = {_value(float(q.cutoff))}", f"order = {q.order}",
                f"method = {_value(q.method)}"]
    if law.model_based is not None and law.model_based.model_parameters:
        out += ["[laws.model_parameters]"] + [
            f"{k} = {_value(float(v))}" for k, v in law.model_based.model_parameters.items()]
    return out


def experiment_toml(cfg: ExperimentConfig, *, header: str | None = None,
                    law_comments: Mapping[str, str] | None = None) -> str:
    """TOML text of ``cfg`` (``header`` and ``law_comments[name]`` become ``#`` comments)."""
    law_comments = law_comments or {}
    out = _comment(header) + [f"name = {_value(cfg.name)}",
                              f"description = {_value(cfg.description)}",
                              f"iterations = {cfg.iterations}", ""]
    out += _plant(cfg.plant)
    out += ["", "[trial]", f"duration = {_value(float(cfg.trial.duration))}",
            f"step = {_value(float(cfg.trial.step))}"]
    ref = cfg.reference
    if ref.csv_path is not None:
        out += ["", "[reference]", f"csv = {_value(ref.csv_path)}"]
    if ref.constants:
        out += ["", "[reference.constants]"] + [f"{_key(k)} = {_value(float(v))}"
                                                 for k, v in ref.constants.items()]
    out += ["", "[reference.signals]"] + [f"{_key(k)} = {_value(v)}" for k, v in
                                          ref.expressions.items()]
    stop = cfg.stop
    out += ["", "[stop]", f"divergence_factor = {_value(float(stop.divergence_factor))}"]
    if stop.tolerance is not None:
        out.append(f"tolerance = {_value(float(stop.tolerance))}")
    for law in cfg.laws:
        out += _law(law, law_comments.get(law.name))
    return "\n".join(out) + "\n"
