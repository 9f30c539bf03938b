"""A :class:`~ilc_cosim.plants.Plant` made of connected FMUs, described by an SSP file.

Every component is an :class:`~ilc_cosim.plants.FmuPlant` (archive checks, parameters,
reset, types), opened with the inputs its connections and the plant mapping feed and
the outputs they read. :mod:`ilc_cosim.plants.system_graph` checks the connections and
fixes the order; the master steps the components at a fixed communication step:

* **Gauss-Seidel** (default): components in order, each taking its linked inputs from
  its sources just before it steps (sources already stepped give their values at
  t + h, the others at t); afterwards links into inputs with direct feedthrough are
  propagated so that every output at t + h is consistent.
* **Jacobi**: every component steps with the values gathered at t (libcosim's
  fixed-step algorithm).

At t = 0 (after every reset) all links are propagated once in topological order. With
a C compiler and co-simulation components of Float64 signals, the master runs in C
(:mod:`ilc_cosim.plants.system_native`) and the compiled ILC trial loop drives the
system as one FMU; otherwise in Python (same calls in the same order: the same
numbers). Neither allocates per step (the Python master moves values with ``np.take``
into preallocated views, ``mode="clip"``: unbuffered).
"""

from __future__ import annotations

import shutil
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ilc_cosim.exceptions import BuildError, ConfigError, FmuError
from ilc_cosim.plants.archive import ArchiveLimits
from ilc_cosim.plants.closing import ClosesOnExit
from ilc_cosim.plants.fmu_handles import NativeInterface, read_fmu_description, status_name
from ilc_cosim.plants.fmu_plant import FmuPlant
from ilc_cosim.plants.ssp import SystemDescription, open_ssp
from ilc_cosim.plants.system_graph import MASTERS, Port, SystemGraph, analyse_system

__all__ = ["SystemPlant", "component_ports"]


def component_ports(name: str, md: Any) -> dict[str, Port]:
    """Inputs and outputs of an FMU's model description as :class:`Port` records."""
    deps: dict[str, tuple[str, ...] | None] = {}
    for unknown in getattr(md, "outputs", None) or ():
        d = unknown.dependencies
        deps[unknown.variable.name] = (None if d is None else
                                       tuple(v.name for v in d if v.causality == "input"))
    ports = {}
    for v in md.modelVariables:
        if v.causality not in ("input", "output"):
            continue
        unit = v.unit or getattr(getattr(v, "declaredType", None), "unit", None) or ""
        ports[v.name] = Port(name, v.name, v.causality, v.type, unit,
                             deps.get(v.name) if v.causality == "output" else None)
    return ports


def _strip(exc: Exception, path: Path) -> str:
    """The message of ``exc`` without the extraction path it starts with."""
    text = str(exc)
    return text[len(str(path)) + 2:] if text.startswith(f"{path}: ") else text


@dataclass
class _Comp:
    name: str
    plant: FmuPlant
    inputs: list[str]
    outputs: list[str]
    u: np.ndarray
    y: np.ndarray  # a view into the system's output vector
    link_src: np.ndarray  # flat output index feeding each linked input (first inputs)
    u_linked: np.ndarray  # view of u
    ext_index: np.ndarray  # system input feeding each external input (last inputs)
    u_ext: np.ndarray  # view of u
    feedthrough: bool


class SystemPlant(ClosesOnExit):
    """A plant made of FMUs connected by an SSP system description.

    Parameters
    ----------
    path : path-like
        The ``.ssp`` archive (or a ``SystemStructure.ssd`` beside its FMUs).
    inputs : sequence of str
        The system's inputs the law drives: system input connectors or
        ``"component.input"`` (an input no connection feeds).
    outputs : sequence of str
        Outputs read per sample: system output connectors or ``"component.output"``.
    velocity_of : Mapping[str, str] or None
        Position-output -> velocity-output pairs (names among ``outputs``).
    parameters, start_values : Mapping[str, float] or None
        By ``"component.variable"``; override the SSP's parameter bindings.
    master : {"gauss_seidel", "jacobi"}
        The master algorithm (module docstring).
    order : sequence of str or None
        Stepping order of the components (default: along the connection graph).
    native : bool
        Use the compiled master when possible.
    limits : ArchiveLimits or None
        Archive limits, applied to the SSP and to every component FMU.

    Raises
    ------
    ConfigError
        On a malformed SSP, a connection between incompatible types or units, a dangling
        input, an algebraic loop or an unknown name (each naming the file and connector).
    FmuError
        If the SSP archive or a component FMU is hostile or fails to load.
    """

    def __init__(
        self,
        path: str | Path,
        *,
        inputs: Sequence[str],
        outputs: Sequence[str],
        velocity_of: Mapping[str, str] | None = None,
        parameters: Mapping[str, Any] | None = None,
        start_values: Mapping[str, Any] | None = None,
        master: str = "gauss_seidel",
        order: Sequence[str] | None = None,
        native: bool = True,
        limits: ArchiveLimits | None = None,
    ) -> None:
        if master not in MASTERS:
            raise ConfigError(f"{path}: master: expected one of {', '.join(MASTERS)}, "
                              f"got {master!r}")
        self.path = Path(path)
        self.master = master
        self._comps: list[_Comp] = []
        self._closed = False
        self._dir: Path | None = None
        self._native: Any = None
        self.t = 0.0
        desc, self._dir = open_ssp(self.path, limits)
        try:
            self._build(desc, inputs, outputs, velocity_of, parameters, start_values, order,
                        native, limits)
        except BaseException:
            self.close()
            raise

    # -- set-up ----------------------------------------------------------------------
    def _build(self, desc: SystemDescription, inputs, outputs, velocity_of, parameters,
               start_values, order, native, limits) -> None:
        self.description = desc
        self.model_name = desc.name
        self.checksum = desc.sha256
        ports = {}
        self._md = {}
        for comp in desc.components:
            md, _, _ = read_fmu_description(comp.path, limits, "co_simulation")
            self._md[comp.name] = md
            ports[comp.name] = component_ports(comp.name, md)
        graph = analyse_system(desc, ports, order)
        self.graph: SystemGraph = graph
        self.order = graph.order
        where = self.path
        # the system's inputs: a system input connector, or an unconnected component input
        fed = {lk.dst.label for lk in graph.links} | {
            p.label for ps in graph.system_inputs.values() for p in ps}
        ext_in: list[tuple[Port, ...]] = []
        for name in inputs:
            if name in graph.system_inputs:
                targets = graph.system_inputs[name]
                if not targets:
                    raise ConfigError(f"{where}: system input {name!r} is connected to nothing")
            else:
                port = self._port(ports, name, "input")
                if port.label in fed:
                    raise ConfigError(f"{where}: input {name!r} is already fed by a "
                                      "connection; map a system input or an unconnected one")
                targets = (port,)
            ext_in.append(targets)
        mapped = {p.label for t in ext_in for p in t}
        for comp in desc.components:  # dangling inputs: declared, neither fed nor mapped
            for c in comp.connectors:
                label = f"{comp.name}.{c.name}"
                if c.kind == "input" and label not in fed and label not in mapped:
                    raise ConfigError(f"{where}: dangling input {label}: a connector of "
                                      f"component {comp.name!r} that no connection feeds and "
                                      "the plant does not map as an input")
        for name in graph.system_inputs:
            if name not in inputs:
                raise ConfigError(f"{where}: dangling input {name!r}: a system input the "
                                  "plant does not map (plant.inputs)")
        ext_out: list[Port] = []
        for name in outputs:
            ext_out.append(graph.system_outputs.get(name) or self._port(ports, name, "output"))
        self.input_names = tuple(inputs)
        self.output_names = tuple(outputs)
        self.velocity_of = dict(velocity_of or {})
        for pos, vel in self.velocity_of.items():
            for n in (pos, vel):
                if n not in self.output_names:
                    raise ConfigError(f"{where}: velocity_of names {n!r}, which is not among "
                                      f"the outputs ({', '.join(self.output_names)})")
        settings = self._settings(desc, parameters, start_values)
        self._open(desc, graph, ext_in, ext_out, settings)
        self._y_out_index = np.array([self._flat[p.label] for p in ext_out], dtype=np.intp)
        self.input_limits = self._input_limits(ext_in)
        if native:
            self._try_native(graph, ext_in, ext_out)
        self._initialise()

    def _port(self, ports, name: str, causality: str) -> Port:
        element, dot, var = name.partition(".")
        if not dot or element not in ports:
            raise ConfigError(f"{self.path}: {causality} {name!r}: expected a system "
                              f"{causality} connector or 'component.variable' (components: "
                              f"{', '.join(ports)})")
        md = self._md[element]
        known = {v.name: v for v in md.modelVariables}
        if var not in known:
            from ilc_cosim.plants.fmu_variables import _unknown

            raise _unknown(var, known, causality, self.description.component(element).path)
        port = ports[element].get(var)
        if causality == "input" and (port is None or port.causality != "input"):
            raise ConfigError(f"{self.path}: input {name!r} has causality "
                              f"{known[var].causality!r}; expected an input")
        if port is None:  # a local variable as output: FmuPlant decides (and warns)
            v = known[var]
            unit = v.unit or getattr(getattr(v, "declaredType", None), "unit", None) or ""
            port = Port(element, var, v.causality, v.type, unit, None)
        return port

    def _settings(self, desc, parameters, start_values) -> dict[str, tuple[dict, dict]]:
        out = {c.name: (dict(c.parameters), {}) for c in desc.components}
        for kind, values in (("parameter", parameters), ("start value", start_values)):
            for key, value in (values or {}).items():
                element, dot, var = key.partition(".")
                if not dot or element not in out:
                    raise ConfigError(f"{self.path}: {kind} {key!r}: expected "
                                      "'component.variable' with a component of "
                                      f"{desc.name!r} ({', '.join(out)})")
                out[element][0 if kind == "parameter" else 1][var] = value
        return out

    def _open(self, desc, graph: SystemGraph, ext_in, ext_out, settings) -> None:
        names = [c.name for c in desc.components]
        ins: dict[str, list[str]] = {n: [] for n in names}
        outs: dict[str, list[str]] = {n: [] for n in names}
        for lk in graph.links:
            if lk.dst.name not in ins[lk.dst.component]:
                ins[lk.dst.component].append(lk.dst.name)
            if lk.src.name not in outs[lk.src.component]:
                outs[lk.src.component].append(lk.src.name)
        n_linked = {n: len(ins[n]) for n in names}
        ext_of: dict[str, list[int]] = {n: [] for n in names}
        for i, targets in enumerate(ext_in):
            for p in targets:
                ins[p.component].append(p.name)
                ext_of[p.component].append(i)
        for p in ext_out:
            if p.name not in outs[p.component]:
                outs[p.component].append(p.name)
        self._flat: dict[str, int] = {}
        offset = 0
        for n in names:
            for o in outs[n]:
                self._flat[f"{n}.{o}"] = offset
                offset += 1
        self._y_all = np.zeros(offset)
        offset = 0
        for comp in desc.components:
            n = comp.name
            params, starts = settings[n]
            try:
                plant = FmuPlant(comp.path, inputs=ins[n], outputs=outs[n],
                                 parameters=params, start_values=starts,
                                 interface="co_simulation", instance_name=n)
            except (ConfigError, FmuError) as exc:
                raise type(exc)(f"{self.path}: component {n!r} ({comp.source}): "
                                f"{_strip(exc, comp.path)}") from exc
            u = np.zeros(len(ins[n]))
            # links into n in the order of ins[n] (its first n_linked inputs)
            by_input = {lk.dst.name: self._flat[lk.src.label] for lk in graph.links
                        if lk.dst.component == n}
            src = [by_input[i] for i in ins[n][:n_linked[n]]]
            k = n_linked[n]
            self._comps.append(_Comp(
                name=n, plant=plant, inputs=ins[n], outputs=outs[n], u=u,
                y=self._y_all[offset:offset + len(outs[n])],
                link_src=np.array(src, dtype=np.intp), u_linked=u[:k],
                ext_index=np.array(ext_of[n], dtype=np.intp), u_ext=u[k:],
                feedthrough=any(lk.dst.component == n for lk in
                                (graph.links[j] for j in graph.feedthrough)),
            ))
            offset += len(outs[n])
        self._index = {c.name: i for i, c in enumerate(self._comps)}
        self._order = [self._comps[self._index[n]] for n in graph.order]
        # per link: (target comp, position of its input, flat source index)
        self._links = [(self._comps[self._index[lk.dst.component]],
                        self._comps[self._index[lk.dst.component]].inputs.index(lk.dst.name),
                        self._flat[lk.src.label]) for lk in graph.links]
        # per feedthrough link: (target comp, a one-element view of its input, source index)
        self._ft_links = [(comp, comp.u[k:k + 1], np.array([src], dtype=np.intp))
                          for comp, k, src in (self._links[j] for j in graph.feedthrough)]
        self._ext_ft = [c for c in self._comps if c.ext_index.size and c.feedthrough]
        self._readers = [c for c in self._comps
                         if any(p.component == c.name for p in ext_out)]

    def _input_limits(self, ext_in) -> tuple[np.ndarray, np.ndarray]:
        lo = np.full(len(ext_in), -np.inf)
        hi = np.full(len(ext_in), np.inf)
        for i, targets in enumerate(ext_in):
            for p in targets:
                c = self._comps[self._index[p.component]]
                k = c.inputs.index(p.name)
                clo, chi = c.plant.input_limits
                lo[i], hi[i] = max(lo[i], clo[k]), min(hi[i], chi[k])
        return lo, hi

    def _try_native(self, graph: SystemGraph, ext_in, ext_out) -> None:
        if not all(c.plant.supports_native for c in self._comps):
            return
        from ilc_cosim.plants.system_native import NativeSystem

        def vr(p: Port, kind: str) -> int:
            c = self._comps[self._index[p.component]]
            iface = c.plant.native_interface()
            names = c.inputs if kind == "in" else c.outputs
            arr = iface.vr_in if kind == "in" else iface.vr_out
            return int(arr[names.index(p.name)])

        links = [(self._index[lk.src.component], vr(lk.src, "out"),
                  self._index[lk.dst.component], vr(lk.dst, "in")) for lk in graph.links]
        try:
            self._native = NativeSystem(
                len(self._comps), [self._index[n] for n in graph.order], links,
                list(graph.feedthrough),
                [[(self._index[p.component], vr(p, "in")) for p in t] for t in ext_in],
                [(self._index[p.component], vr(p, "out")) for p in ext_out],
                jacobi=self.master == "jacobi")
        except BuildError:
            self._native = None

    # -- stepping --------------------------------------------------------------------
    def _initialise(self) -> None:
        """At t = 0: read every output, propagate every link once (topological order)."""
        for c in self._comps:
            c.plant.read(c.y)
        for comp, k, s in self._links:
            comp.u[k] = self._y_all[s]
            comp.plant.set_inputs(comp.u)
            comp.plant.read(comp.y)
        self.t = 0.0

    def reset(self) -> None:
        """Every component back to t = 0 (parameters and start values re-applied)."""
        self._check_open()
        for c in self._comps:
            c.u.fill(0.0)
            c.plant.reset()
        self._initialise()

    def read(self, out: np.ndarray) -> None:
        """Write the system outputs into ``out`` (shape ``(n_outputs,)``), in place."""
        for c in self._readers:
            c.plant.read(c.y)
        np.take(self._y_all, self._y_out_index, out=out, mode="clip")

    def step(self, u: np.ndarray, dt: float) -> None:
        """Apply ``u`` (held) and advance every component by ``dt`` seconds."""
        try:
            self._step(u, dt)
        except FmuError as exc:
            raise FmuError(f"{self.path}: {exc}") from exc
        self.t += dt

    def _step(self, u: np.ndarray, dt: float) -> None:
        y_all = self._y_all
        for c in self._comps:
            if c.ext_index.size:
                np.take(u, c.ext_index, out=c.u_ext, mode="clip")
        for c in self._ext_ft:  # feedthrough of a new system input, as the C master sees it
            c.plant.set_inputs(c.u)
            c.plant.read(c.y)
        if self.master == "jacobi":
            for c in self._order:
                c.plant.step(c.u, dt)
            for c in self._order:
                c.plant.read(c.y)
            for c in self._comps:
                np.take(y_all, c.link_src, out=c.u_linked, mode="clip")
        else:
            for c in self._order:
                np.take(y_all, c.link_src, out=c.u_linked, mode="clip")
                c.plant.step(c.u, dt)
                c.plant.read(c.y)
            for comp, view, src in self._ft_links:
                np.take(y_all, src, out=view, mode="clip")
                comp.plant.set_inputs(comp.u)
                comp.plant.read(comp.y)

    # -- the compiled master ---------------------------------------------------------
    @property
    def supports_native(self) -> bool:
        """Whether the compiled master runs this system (see the module docstring)."""
        return self._native is not None

    def native_interface(self) -> NativeInterface:
        """The system as one FMI 2.0 "FMU" for the compiled trial loop; valid until the
        next :meth:`reset` (fetch it again after every reset).

        Raises
        ------
        FmuError
            Unless :attr:`supports_native`.
        """
        self._check_open()
        if self._native is None:
            raise FmuError(f"{self.path}: no compiled master for this system (no C "
                           "compiler, or a component that is not plain co-simulation)")
        self._native.bind([c.plant.native_interface() for c in self._comps])
        if self.master == "jacobi":
            self._native.gather()
        return self._native.interface()

    def finish_native(self, t: float, failure: tuple[str, int] | None = None) -> None:
        """Record the time a compiled loop reached; raise a component's failure, naming it."""
        self.t = t
        for c in self._comps:
            c.plant.t = t
        if failure is None:
            return
        what, status = failure
        index, stage = self._native.failure if self._native is not None else (-1, 0)
        if index >= 0:
            c = self._comps[index]
            action = {1: "reading an output", 2: "setting an input",
                      3: f"doStep from t = {t!r} s",
                      4: "doStep (the FMU set terminateSimulation)"}.get(stage, what)
            source = self.description.component(c.name).source
            raise FmuError(f"{self.path}: component {c.name!r} ({source}): {action} failed "
                           f"at t = {t!r} s with FMI status {status} ({status_name(status)})"
                           f"{c.plant._log_tail()}")
        raise FmuError(f"{self.path}: {what} failed at t = {t!r} s with FMI status {status}")

    # -- info and life cycle ---------------------------------------------------------
    @property
    def components(self) -> dict[str, FmuPlant]:
        """The component plants by name (for inspection, not for stepping)."""
        return {c.name: c.plant for c in self._comps}

    def info(self) -> dict:
        """What the system is, for ``run.json``."""
        return {
            "kind": "system", "ssp": str(self.path), "model": self.model_name,
            "sha256": self.checksum, "master": self.master, "order": list(self.order),
            "compiled_master": self._native is not None,
            "components": {c.name: {"fmu": self.description.component(c.name).source,
                                    "model": c.plant.model_name,
                                    "sha256": c.plant.checksum} for c in self._comps},
        }

    def units(self) -> dict[str, str]:
        """Unit of every mapped input and output (``""`` where none is declared)."""
        out = {}
        for name in (*self.input_names, *self.output_names):
            label = name
            if name in self.graph.system_outputs:
                label = self.graph.system_outputs[name].label
            elif name in self.graph.system_inputs and self.graph.system_inputs[name]:
                label = self.graph.system_inputs[name][0].label
            element, _, var = label.partition(".")
            md = self._md.get(element)
            v = next((v for v in md.modelVariables if v.name == var), None) if md else None
            out[name] = (v.unit or getattr(getattr(v, "declaredType", None), "unit", None)
                         or "") if v is not None else ""
        return out

    def _check_open(self) -> None:
        if self._closed:
            raise FmuError(f"{self.path}: the plant is closed")

    def close(self) -> None:
        """Close every component and delete the extracted SSP (idempotent)."""
        if self._closed:
            return
        self._closed = True
        for c in self._comps:
            c.plant.close()
        self._comps = []
        self._native = None
        if self._dir is not None:
            shutil.rmtree(self._dir, ignore_errors=True)
            self._dir = None

