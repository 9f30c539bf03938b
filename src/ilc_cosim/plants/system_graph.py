"""Check the connections of an SSP system and derive the order of its master.

Checks (each a :class:`~ilc_cosim.exceptions.ConfigError` naming the SSP file and the
connector): every connection joins an output (or a system input) to an input (or a
system output) that exist in the FMUs with that causality; the types agree (and are
Real / Float64: the master moves doubles); the units agree where both sides declare one
(no unit conversion is done); the SSD's own connector types and units agree with the
FMU's; an input has at most one incoming connection.

**Algebraic loops** are refused, not iterated: a cycle of connections in which every
component passes the value on through direct feedthrough (an output that depends on the
input, from ``<ModelStructure>``; an output without a ``dependencies`` attribute depends
on every input, as FMI says) is named in the error. Cycles through a state (a drive's
torque, an arm's angle) are ordinary co-simulation coupling and are allowed.

**Order.** Gauss-Seidel steps the components one after the other along the connection
graph (a topological order; inside a cycle, the component first in the SSD goes first,
so it sees the values of the previous communication point); each component's inputs are
taken just before it steps. Jacobi steps all with the values of the previous point.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from ilc_cosim.exceptions import ConfigError
from ilc_cosim.plants.ssp import SystemDescription

__all__ = ["Port", "Link", "SystemGraph", "analyse_system", "MASTERS"]

MASTERS = ("gauss_seidel", "jacobi")
_REAL = {"Real", "Float64"}
_NORMAL = {"Float64": "Real", "Float32": "Real", "Int32": "Integer", "Int64": "Integer",
           "Int16": "Integer", "Int8": "Integer", "UInt8": "Integer", "UInt16": "Integer",
           "UInt32": "Integer", "UInt64": "Integer"}


@dataclass(frozen=True)
class Port:
    """A variable of a component FMU: causality, FMI type, unit and (outputs) the inputs
    it depends on directly (None: every input, FMI's default)."""

    component: str
    name: str
    causality: str
    type: str
    unit: str
    depends_on: tuple[str, ...] | None = None

    @property
    def label(self) -> str:
        return f"{self.component}.{self.name}"


@dataclass(frozen=True)
class Link:
    """A connection between two components: output ``src`` feeds input ``dst``."""

    src: Port
    dst: Port


@dataclass(frozen=True)
class SystemGraph:
    """What the master needs: components in stepping order, the links, which component
    inputs each system input feeds and which output each system output reads.

    Attributes
    ----------
    order : tuple of str
        Components in the order they step (Gauss-Seidel; Jacobi steps them in this
        order too, with the values of the previous communication point).
    links : tuple of Link
        Component-to-component connections, in a topological order of the feedthrough
        graph (propagating them in this order makes every output consistent).
    feedthrough : tuple of int
        Indices of ``links`` whose input an output of its component depends on directly.
    system_inputs : Mapping[str, tuple of Port]
        System input connector -> the component inputs it drives.
    system_outputs : Mapping[str, Port]
        System output connector -> the component output it shows.
    """

    order: tuple[str, ...]
    links: tuple[Link, ...]
    feedthrough: tuple[int, ...]
    system_inputs: Mapping[str, tuple[Port, ...]]
    system_outputs: Mapping[str, Port]


def _type(t: str) -> str:
    return _NORMAL.get(t, t)


def _endpoint(desc: SystemDescription, ports: Mapping[str, Mapping[str, Port]],
              element: str | None, connector: str, role: str) -> Port | str:
    """The component port of one end of a connection, or the system connector's name."""
    where = desc.path
    if element is None:
        sc = next((c for c in desc.connectors if c.name == connector), None)
        want = "input" if role == "start" else "output"
        if sc is None:
            raise ConfigError(f"{where}: connection {role} {connector!r} is no connector of "
                              "the system")
        if sc.kind != want:
            raise ConfigError(f"{where}: system connector {connector!r} has kind {sc.kind!r}; "
                              f"a connection {role} on the system needs kind {want!r}")
        return connector
    comp = desc.component(element)
    if comp is None:
        raise ConfigError(f"{where}: connection {role} {element}.{connector}: no component "
                          f"{element!r} (components: "
                          f"{', '.join(c.name for c in desc.components)})")
    label = f"{element}.{connector}"
    declared = comp.connector(connector)
    if declared is None:
        raise ConfigError(f"{where}: connection {role} {label}: {connector!r} is not a "
                          f"connector of component {element!r} in the SSD")
    port = ports[element].get(connector)
    if port is None:
        raise ConfigError(f"{where}: connector {label}: the FMU {comp.source} has no "
                          f"variable {connector!r}")
    want = "output" if role == "start" else "input"
    if port.causality != want or declared.kind != want:
        raise ConfigError(f"{where}: connector {label}: a connection {role} must be an "
                          f"{want}, got causality {port.causality!r} (kind {declared.kind!r})")
    if declared.type is not None and declared.type != _type(port.type):
        raise ConfigError(f"{where}: connector {label}: the SSD says {declared.type}, the FMU "
                          f"{comp.source} says {port.type}")
    if declared.unit and port.unit and declared.unit != port.unit:
        raise ConfigError(f"{where}: connector {label}: the SSD gives unit {declared.unit!r}, "
                          f"the FMU {comp.source} {port.unit!r}")
    return port


def _check_compatible(where: object, a: Port, b: Port) -> None:
    if _type(a.type) != _type(b.type):
        raise ConfigError(f"{where}: connection {a.label} -> {b.label}: incompatible types "
                          f"({a.type} -> {b.type})")
    if a.type not in _REAL or b.type not in _REAL:
        raise ConfigError(f"{where}: connection {a.label} -> {b.label}: type {a.type} -> "
                          f"{b.type}; the system master connects Real (Float64) variables only")
    if a.unit and b.unit and a.unit != b.unit:
        raise ConfigError(f"{where}: connection {a.label} -> {b.label}: incompatible units "
                          f"({a.unit!r} -> {b.unit!r}; no unit conversion is done)")


def _feeds(port_in: Port, ports: Mapping[str, Port]) -> list[Port]:
    """Outputs of the same component that depend directly on the input ``port_in``."""
    return [p for p in ports.values() if p.causality == "output"
            and (p.depends_on is None or port_in.name in p.depends_on)]


def _algebraic_loop(where: object, links: Sequence[Link],
                    ports: Mapping[str, Mapping[str, Port]]) -> list[int]:
    """Indices of ``links`` in a topological order of the variable graph (connections and
    direct feedthrough); raises on a cycle, naming it."""
    into: dict[str, list[int]] = {}
    for i, link in enumerate(links):
        into.setdefault(link.src.component, []).append(i)
    # link j follows link i when i's input feeds through to j's source output
    succ: list[list[int]] = []
    for link in links:
        outs = {p.name for p in _feeds(link.dst, ports[link.dst.component])}
        succ.append([j for j in into.get(link.dst.component, ()) if links[j].src.name in outs])
    state = [0] * len(links)
    order: list[int] = []
    stack: list[int] = []

    def visit(i: int) -> None:
        state[i] = 1
        stack.append(i)
        for j in succ[i]:
            if state[j] == 1:
                loop = stack[stack.index(j):] + [j]
                path = " -> ".join(f"{links[k].src.label} -> {links[k].dst.label}"
                                   for k in loop[:-1])
                raise ConfigError(
                    f"{where}: algebraic loop: {path} -> {links[j].src.label} (every "
                    "component in it feeds its input straight through to the next output; "
                    "refused, not iterated: break it with a component that has a state)")
            if state[j] == 0:
                visit(j)
        stack.pop()
        state[i] = 2
        order.append(i)

    for i in range(len(links)):
        if state[i] == 0:
            visit(i)
    return order[::-1]


def _stepping_order(names: Sequence[str], links: Sequence[Link]) -> tuple[str, ...]:
    """Kahn's algorithm on the component graph, SSD order breaking ties and cycles."""
    rank = {n: i for i, n in enumerate(names)}
    preds: dict[str, set[str]] = {n: set() for n in names}
    for link in links:
        if link.src.component != link.dst.component:
            preds[link.dst.component].add(link.src.component)
    done: list[str] = []
    left = set(names)
    while left:
        ready = [n for n in left if not (preds[n] & left)]
        pick = min(ready or left, key=rank.__getitem__)
        done.append(pick)
        left.remove(pick)
    return tuple(done)


def analyse_system(
    desc: SystemDescription,
    ports: Mapping[str, Mapping[str, Port]],
    order: Sequence[str] | None = None,
) -> SystemGraph:
    """Check the connections of ``desc`` against the component FMUs' ``ports`` and derive
    the master's order.

    Parameters
    ----------
    desc : SystemDescription
        The parsed SSP.
    ports : Mapping[str, Mapping[str, Port]]
        Per component, its input and output variables by name.
    order : sequence of str or None
        An explicit stepping order (every component once); default: along the graph.

    Raises
    ------
    ConfigError
        On any failed check or an algebraic loop (see the module docstring).
    """
    where = desc.path
    links: list[Link] = []
    sys_in: dict[str, list[Port]] = {c.name: [] for c in desc.connectors if c.kind == "input"}
    sys_out: dict[str, Port] = {}
    fed: dict[str, str] = {}
    for conn in desc.connections:
        start = _endpoint(desc, ports, conn.start_element, conn.start_connector, "start")
        end = _endpoint(desc, ports, conn.end_element, conn.end_connector, "end")
        if isinstance(end, Port):
            if end.label in fed:
                raise ConfigError(f"{where}: input {end.label} has two incoming connections "
                                  f"({fed[end.label]} and {conn.start})")
            fed[end.label] = conn.start
        if isinstance(start, Port) and isinstance(end, Port):
            _check_compatible(where, start, end)
            links.append(Link(start, end))
        elif isinstance(end, Port):  # system input -> component input
            sc = next(c for c in desc.connectors if c.name == start)
            if end.type not in _REAL or sc.type not in (None, "Real"):
                raise ConfigError(f"{where}: system input {start!r} -> {end.label}: the system "
                                  "master connects Real (Float64) variables only")
            if sc.unit and end.unit and sc.unit != end.unit:
                raise ConfigError(f"{where}: connection {start} -> {end.label}: incompatible "
                                  f"units ({sc.unit!r} -> {end.unit!r})")
            sys_in[start].append(end)
        elif isinstance(start, Port):  # component output -> system output
            if end in sys_out:
                raise ConfigError(f"{where}: system output {end!r} has two incoming "
                                  f"connections ({sys_out[end].label} and {start.label})")
            sc = next(c for c in desc.connectors if c.name == end)
            if sc.unit and start.unit and sc.unit != start.unit:
                raise ConfigError(f"{where}: connection {start.label} -> {end}: incompatible "
                                  f"units ({start.unit!r} -> {sc.unit!r})")
            if start.type not in _REAL:
                raise ConfigError(f"{where}: {start.label} -> system output {end!r}: the "
                                  "system master connects Real (Float64) variables only")
            sys_out[end] = start
        else:
            raise ConfigError(f"{where}: connection {start} -> {end} joins two connectors of "
                              "the system itself; not supported")
    topo = _algebraic_loop(where, links, ports)
    links = [links[i] for i in topo]
    ft = tuple(i for i, link in enumerate(links)
               if _feeds(link.dst, ports[link.dst.component]))
    names = [c.name for c in desc.components]
    if order is None:
        steps = _stepping_order(names, links)
    else:
        steps = tuple(order)
        if sorted(steps) != sorted(names):
            raise ConfigError(f"{where}: order {list(steps)} must name every component once "
                              f"({', '.join(names)})")
    return SystemGraph(order=steps, links=tuple(links), feedthrough=ft,
                       system_inputs={k: tuple(v) for k, v in sys_in.items()},
                       system_outputs=sys_out)
