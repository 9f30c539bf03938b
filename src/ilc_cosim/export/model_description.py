"""Variable layout and ``modelDescription.xml`` (FMI 2.0 and 3.0 co-simulation).

Value references (shared by both FMI versions and unique across types, as FMI 3.0
requires):

====================  ===========================================================
``0``                 ``time`` (independent variable)
``vr_p + i``          parameter ``i`` (tunable)
``vr_x0 + i``         start value ``<state>_0`` of state ``i`` (fixed parameter)
``vr_u + i``          input ``i``
``vr_y + i``          output ``i``
``vr_dx + i``         ``der(<state>)`` (local), derivative of state ``i``
``vr_xloc + k``       a state that is not also an output (local)
``vr_nsub``           ``n_substeps`` (Integer / Int32 tunable parameter)
====================  ===========================================================
"""

from __future__ import annotations

from dataclasses import dataclass
from xml.sax.saxutils import quoteattr

import casadi as ca

from ilc_cosim.exceptions import BuildError
from ilc_cosim.model.plant_model import PlantModel, Variable

__all__ = ["Layout", "make_layout", "model_description_xml"]

GENERATION_TOOL = "ilc-cosim"


@dataclass(frozen=True)
class Layout:
    """Value references of an exported model's variables (see the module docstring)."""

    vr_time: int
    vr_p: int
    vr_x0: int
    vr_u: int
    vr_y: int
    vr_dx: int
    vr_xloc: int
    vr_nsub: int
    #: value reference of the variable that holds each state (an output or a local)
    state_vr: tuple[int, ...]
    #: indices of the states exposed as local variables (those that are not outputs)
    local_states: tuple[int, ...]
    #: names of the local state variables
    local_names: tuple[str, ...]


def make_layout(model: PlantModel) -> Layout:
    """Assign value references to every variable of ``model``.

    A state is represented by the output of the same name when that output is the state
    itself (``y[j]`` is ``x[i]``), otherwise by a local variable.

    Raises
    ------
    BuildError
        If a generated variable name (``time``, ``n_substeps``, ``<state>_0``,
        ``der(<state>)``) collides with a model variable.
    """
    vr_p = 1
    vr_x0 = vr_p + model.np
    vr_u = vr_x0 + model.nx
    vr_y = vr_u + model.nu
    vr_dx = vr_y + model.ny
    vr_xloc = vr_dx + model.nx
    out_index = {n: j for j, n in enumerate(model.output_names)}
    state_vr: list[int] = []
    local_states: list[int] = []
    local_names: list[str] = []
    for i, name in enumerate(model.state_names):
        j = out_index.get(name)
        if j is not None and ca.is_equal(model.y[j], model.x[i]):
            state_vr.append(vr_y + j)
        else:
            local_names.append(name if j is None else f"{name}_state")
            state_vr.append(vr_xloc + len(local_states))
            local_states.append(i)
    layout = Layout(
        vr_time=0,
        vr_p=vr_p,
        vr_x0=vr_x0,
        vr_u=vr_u,
        vr_y=vr_y,
        vr_dx=vr_dx,
        vr_xloc=vr_xloc,
        vr_nsub=vr_xloc + len(local_states),
        state_vr=tuple(state_vr),
        local_states=tuple(local_states),
        local_names=tuple(local_names),
    )
    seen: set[str] = set()
    for name in _all_names(model, layout):
        if name in seen:
            raise BuildError(
                f"model {model.name!r}: FMU variable name {name!r} is used twice "
                "(generated names are time, n_substeps, <state>_0, der(<state>))"
            )
        seen.add(name)
    return layout


def _all_names(model: PlantModel, layout: Layout) -> list[str]:
    return (
        ["time", "n_substeps"]
        + list(model.parameter_names)
        + [f"{n}_0" for n in model.state_names]
        + list(model.input_names)
        + list(model.output_names)
        + [f"der({n})" for n in model.state_names]
        + list(layout.local_names)
    )


@dataclass(frozen=True)
class _Var:
    name: str
    vr: int
    causality: str
    variability: str
    initial: str | None = None
    start: float | int | None = None
    unit: str = ""
    description: str = ""
    derivative: int | None = None  # value reference of the state
    integer: bool = False


def _variables(model: PlantModel, layout: Layout, n_substeps: int) -> list[_Var]:
    def real(v: Variable, vr: int, causality: str, variability: str, **kw: object) -> _Var:
        return _Var(v.name, vr, causality, variability, unit=v.unit, description=v.description,
                    **kw)  # type: ignore[arg-type]

    out = [_Var("time", layout.vr_time, "independent", "continuous", unit="s",
                description="simulation time")]
    out += [real(v, layout.vr_p + i, "parameter", "tunable", start=v.default)
            for i, v in enumerate(model.parameters)]
    out.append(_Var("n_substeps", layout.vr_nsub, "parameter", "tunable", start=int(n_substeps),
                    description="RK4 substeps per communication step", integer=True))
    out += [_Var(f"{v.name}_0", layout.vr_x0 + i, "parameter", "fixed", start=v.default,
                 unit=v.unit, description=f"start value of {v.name} ({v.description})")
            for i, v in enumerate(model.states)]
    out += [real(v, layout.vr_u + i, "input", "continuous", start=0.0)
            for i, v in enumerate(model.inputs)]
    out += [real(v, layout.vr_y + i, "output", "continuous", initial="calculated")
            for i, v in enumerate(model.outputs)]
    for k, i in enumerate(layout.local_states):
        v = model.states[i]
        out.append(_Var(layout.local_names[k], layout.vr_xloc + k, "local", "continuous",
                        initial="calculated", unit=v.unit, description=v.description))
    for i, v in enumerate(model.states):
        unit = f"{v.unit}/s" if v.unit else "1/s"
        out.append(_Var(f"der({v.name})", layout.vr_dx + i, "local", "continuous",
                        initial="calculated", unit=unit, description=f"time derivative of {v.name}",
                        derivative=layout.state_vr[i]))
    return out


def _attrs(**kw: object) -> str:
    return "".join(f" {k}={quoteattr(str(v))}" for k, v in kw.items() if v is not None and v != "")


def _num(value: float | int) -> str:
    return str(value) if isinstance(value, int) else repr(float(value))


def model_description_xml(
    model: PlantModel,
    layout: Layout,
    *,
    fmi_version: int,
    n_substeps: int,
    guid: str,
    source_files: tuple[str, ...] = (),
    declare_dependencies: bool = False,
) -> str:
    """Text of ``modelDescription.xml`` for the FMI 2.0 (co-simulation and model exchange) or
    3.0 (co-simulation) FMU.

    Parameters
    ----------
    model : PlantModel
        The exported model.
    layout : Layout
        Its value references (:func:`make_layout`).
    fmi_version : int
        2 or 3.
    n_substeps : int
        Default of the ``n_substeps`` parameter.
    guid : str
        FMI 2.0 ``guid`` / FMI 3.0 ``instantiationToken``.
    source_files : tuple of str
        C files under ``sources/`` to list (FMI 2.0 ``<SourceFiles>``).
    declare_dependencies : bool
        Declare on every output which inputs and states it depends on (the structural
        sparsity of ``dy/du`` and ``dy/dx``), so that an importer can tell direct
        feedthrough (a system master detecting algebraic loops) from state outputs.
        Off by default: without it an output depends on every input (FMI's default),
        and the FMU's bytes stay those of earlier versions.
    """
    variables = _variables(model, layout, n_substeps)
    units = sorted({v.unit for v in variables if v.unit})
    by_vr = {v.vr: v for v in variables}
    head = _attrs(
        fmiVersion="2.0" if fmi_version == 2 else "3.0",
        modelName=model.name,
        description=model.description,
        generationTool=GENERATION_TOOL,
        variableNamingConvention="structured",
        **({"guid": guid, "numberOfEventIndicators": "0"} if fmi_version == 2
           else {"instantiationToken": guid}),
    )
    cs = _attrs(
        modelIdentifier=model.name,
        canHandleVariableCommunicationStepSize="true",
        **({"canGetAndSetFMUstate": "true", "canSerializeFMUstate": "true",
            "providesDirectionalDerivative": "true",
            "canNotUseMemoryManagementFunctions": "true"} if fmi_version == 2
           else {"canGetAndSetFMUState": "true", "canSerializeFMUState": "true",
                 "providesDirectionalDerivatives": "true", "hasEventMode": "false"}),
    )
    lines = ['<?xml version="1.0" encoding="UTF-8"?>', f"<fmiModelDescription{head}>"]
    if fmi_version == 2:  # the FMI 2.0 wrapper also implements model exchange
        me = _attrs(modelIdentifier=model.name, completedIntegratorStepNotNeeded="true",
                    canGetAndSetFMUstate="true", canSerializeFMUstate="true",
                    providesDirectionalDerivative="true",
                    canNotUseMemoryManagementFunctions="true")
        lines.append(f"  <ModelExchange{me}/>")
    if fmi_version == 2 and source_files:
        lines.append(f"  <CoSimulation{cs}>")
        lines.append("    <SourceFiles>")
        lines += [f"      <File{_attrs(name=f)}/>" for f in source_files]
        lines.append("    </SourceFiles>")
        lines.append("  </CoSimulation>")
    else:
        lines.append(f"  <CoSimulation{cs}/>")
    lines.append("  <UnitDefinitions>")
    lines += [f"    <Unit{_attrs(name=u)}/>" for u in units]
    lines.append("  </UnitDefinitions>")
    lines.append('  <DefaultExperiment startTime="0.0" stopTime="10.0" stepSize="0.001"/>')
    lines.append("  <ModelVariables>")
    if fmi_version == 2:
        index = {v.vr: k + 1 for k, v in enumerate(variables)}
        for v in variables:
            lines += _fmi2_variable(v, index)
    else:
        index = {v.vr: v.vr for v in variables}
        lines += [_fmi3_variable(v) for v in variables]
    lines.append("  </ModelVariables>")
    deps = _dependencies(model, layout) if declare_dependencies else None
    lines += _model_structure(variables, by_vr, index, fmi_version, deps)
    lines.append("</fmiModelDescription>")
    return "\n".join(lines) + "\n"


def _fmi2_variable(v: _Var, index: dict[int, int]) -> list[str]:
    attrs = _attrs(name=v.name, valueReference=v.vr, description=v.description,
                   causality=v.causality, variability=v.variability, initial=v.initial)
    start = None if v.start is None else _num(v.start)
    if v.integer:
        inner = f"<Integer{_attrs(start=start)}/>"
    else:
        deriv = None if v.derivative is None else index[v.derivative]
        inner = f"<Real{_attrs(start=start, unit=v.unit, derivative=deriv)}/>"
    return [f"    <ScalarVariable{attrs}>", f"      {inner}", "    </ScalarVariable>"]


def _fmi3_variable(v: _Var) -> str:
    tag = "Int32" if v.integer else "Float64"
    start = None if v.start is None else _num(v.start)
    return (
        f"    <{tag}"
        + _attrs(name=v.name, valueReference=v.vr, description=v.description,
                 causality=v.causality, variability=v.variability, initial=v.initial,
                 start=start, unit=None if v.integer else v.unit, derivative=v.derivative)
        + "/>"
    )


def _dependencies(model: PlantModel, layout: Layout) -> dict[int, list[int]]:
    """Output value reference -> value references of the inputs and states it depends on
    (structural non-zeros of the output Jacobians; a state output depends on nothing)."""
    du = ca.jacobian(model.y, model.u).sparsity()
    dx = ca.jacobian(model.y, model.x).sparsity()
    out: dict[int, list[int]] = {}
    for j in range(model.ny):
        vr = layout.vr_y + j
        states = [layout.state_vr[i] for i in range(model.nx) if dx.has_nz(j, i)]
        if states == [vr]:  # the output is a continuous state: a known, no dependency
            out[vr] = []
            continue
        out[vr] = ([layout.vr_u + i for i in range(model.nu) if du.has_nz(j, i)]
                   + [s for s in states if s != vr])
    return out


def _model_structure(
    variables: list[_Var], by_vr: dict[int, _Var], index: dict[int, int], fmi_version: int,
    deps: dict[int, list[int]] | None = None,
) -> list[str]:
    outputs = [v for v in variables if v.causality == "output"]
    derivs = [v for v in variables if v.derivative is not None]
    initial = {v.vr for v in outputs}
    for d in derivs:
        initial.add(d.vr)
        if by_vr[d.derivative].initial in ("approx", "calculated"):  # type: ignore[index]
            initial.add(d.derivative)  # type: ignore[arg-type]
    initial_vars = sorted((by_vr[r] for r in initial), key=lambda v: index[v.vr])
    lines = ["  <ModelStructure>"]
    if fmi_version == 2:
        for tag, group in (("Outputs", outputs), ("Derivatives", derivs),
                           ("InitialUnknowns", initial_vars)):
            lines.append(f"    <{tag}>")
            lines += [f'      <Unknown index="{index[v.vr]}"{_deps(v, deps, index, tag)}/>'
                      for v in group]
            lines.append(f"    </{tag}>")
    else:
        for tag, group in (("Output", outputs), ("ContinuousStateDerivative", derivs),
                           ("InitialUnknown", initial_vars)):
            lines += [f'    <{tag} valueReference="{v.vr}"{_deps(v, deps, index, tag)}/>'
                      for v in group]
    lines.append("  </ModelStructure>")
    return lines


def _deps(v: _Var, deps: dict[int, list[int]] | None, index: dict[int, int], tag: str) -> str:
    if deps is None or tag not in ("Outputs", "Output") or v.vr not in deps:
        return ""
    return f' dependencies="{" ".join(str(index[d]) for d in deps[v.vr])}"'
