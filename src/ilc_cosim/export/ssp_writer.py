"""Write an SSP 1.0 system: ``SystemStructure.ssd`` with its FMUs under ``resources/``.

A small writer for the systems this project builds (and for tests): one flat
``<ssd:System>`` of FMU components, their connectors (taken from each FMU's
``modelDescription.xml`` unless given), the connections between them, optional
system-level connectors, and parameter bindings per component, inline
(``<ssd:ParameterValues>``) or as ``resources/<component>.ssv`` files. The archive is
reproducible (sorted members, fixed timestamps) and written atomically.
"""

from __future__ import annotations

import zipfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from xml.sax.saxutils import quoteattr

from ilc_cosim.atomic import atomic_path
from ilc_cosim.exceptions import ConfigError

__all__ = ["ConnectorSpec", "ComponentSpec", "ConnectionSpec", "ssd_text", "write_ssp",
           "fmu_connectors"]

NS = {
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
}
_ZIP_DATE = (1980, 1, 1, 0, 0, 0)
_TYPES = ("Real", "Integer", "Boolean", "String")
_FMI3_TYPES = {"Float64": "Real", "Float32": "Real", "Int32": "Integer", "Int64": "Integer"}


@dataclass(frozen=True)
class ConnectorSpec:
    """One connector: ``kind`` input / output / parameter, SSP ``type`` and ``unit``."""

    name: str
    kind: str
    type: str = "Real"
    unit: str = ""


@dataclass(frozen=True)
class ComponentSpec:
    """An FMU component of the system.

    Parameters
    ----------
    name : str
        Element name (connectors are addressed as ``name.connector``).
    fmu : Path
        The FMU file; stored as ``resources/<file name>``.
    parameters : Mapping[str, float]
        Parameter values bound to the component (an SSP parameter binding).
    connectors : tuple of ConnectorSpec or None
        ``None``: every input and output of the FMU, with its type and unit.
    """

    name: str
    fmu: Path
    parameters: Mapping[str, float] = field(default_factory=dict)
    connectors: tuple[ConnectorSpec, ...] | None = None


@dataclass(frozen=True)
class ConnectionSpec:
    """``start`` -> ``end``, each ``"element.connector"`` or a system connector name."""

    start: str
    end: str


def fmu_connectors(fmu: Path) -> tuple[ConnectorSpec, ...]:
    """Connectors for every input and output variable of ``fmu`` (FMI 2 or 3)."""
    import fmpy

    md = fmpy.read_model_description(str(fmu))
    out = []
    for v in md.modelVariables:
        if v.causality not in ("input", "output"):
            continue
        kind = _FMI3_TYPES.get(v.type, v.type)
        unit = v.unit or getattr(v.declaredType, "unit", None) or ""
        out.append(ConnectorSpec(v.name, v.causality, kind if kind in _TYPES else "Real", unit))
    return tuple(out)


def _split(ref: str) -> tuple[str | None, str]:
    element, dot, connector = ref.partition(".")
    return (element, connector) if dot else (None, ref)


def _connector_xml(c: ConnectorSpec, indent: str) -> list[str]:
    if c.type not in _TYPES:
        raise ConfigError(f"connector {c.name!r}: type {c.type!r} is not one of "
                          f"{', '.join(_TYPES)}")
    unit = f" unit={quoteattr(c.unit)}" if c.unit and c.type == "Real" else ""
    return [f"{indent}<ssd:Connector name={quoteattr(c.name)} kind={quoteattr(c.kind)}>",
            f"{indent}  <ssc:{c.type}{unit}/>",
            f"{indent}</ssd:Connector>"]


def _parameter_set_xml(name: str, values: Mapping[str, float], indent: str,
                       root: bool = False) -> list[str]:
    ns = "".join(f" xmlns:{k}={quoteattr(v)}" for k, v in NS.items() if k == "ssv") if root \
        else ""
    lines = [f'{indent}<ssv:ParameterSet{ns} version="1.0" name={quoteattr(name)}>',
             f"{indent}  <ssv:Parameters>"]
    for pname, value in values.items():
        lines += [f"{indent}    <ssv:Parameter name={quoteattr(pname)}>",
                  f'{indent}      <ssv:Real value="{float(value)!r}"/>',
                  f"{indent}    </ssv:Parameter>"]
    lines += [f"{indent}  </ssv:Parameters>", f"{indent}</ssv:ParameterSet>"]
    return lines


def ssd_text(
    name: str,
    components: Sequence[ComponentSpec],
    connections: Sequence[ConnectionSpec],
    connectors: Sequence[ConnectorSpec] = (),
    *,
    parameter_files: bool = False,
) -> tuple[str, dict[str, str]]:
    """Text of ``SystemStructure.ssd`` and of the ``.ssv`` files it references
    (``{member name: text}``, empty unless ``parameter_files``)."""
    ns = "".join(f" xmlns:{k}={quoteattr(v)}" for k, v in NS.items())
    lines = ['<?xml version="1.0" encoding="UTF-8"?>',
             f'<ssd:SystemStructureDescription{ns} version="1.0" name={quoteattr(name)}>',
             f"  <ssd:System name={quoteattr(name)}>"]
    if connectors:
        lines.append("    <ssd:Connectors>")
        for c in connectors:
            lines += _connector_xml(c, "      ")
        lines.append("    </ssd:Connectors>")
    files: dict[str, str] = {}
    lines.append("    <ssd:Elements>")
    for comp in components:
        source = f"resources/{Path(comp.fmu).name}"
        lines.append(f"      <ssd:Component name={quoteattr(comp.name)} "
                     f'type="application/x-fmu-sharedlibrary" source={quoteattr(source)}>')
        conns = comp.connectors if comp.connectors is not None else fmu_connectors(comp.fmu)
        if conns:
            lines.append("        <ssd:Connectors>")
            for c in conns:
                lines += _connector_xml(c, "          ")
            lines.append("        </ssd:Connectors>")
        if comp.parameters:
            lines += ["        <ssd:ParameterBindings>"]
            if parameter_files:
                member = f"resources/{comp.name}.ssv"
                files[member] = "\n".join(
                    ['<?xml version="1.0" encoding="UTF-8"?>',
                     *_parameter_set_xml(comp.name, comp.parameters, "", root=True)]) + "\n"
                lines.append(f"          <ssd:ParameterBinding source={quoteattr(member)}/>")
            else:
                lines += ["          <ssd:ParameterBinding>",
                          "            <ssd:ParameterValues>",
                          *_parameter_set_xml(comp.name, comp.parameters, "              "),
                          "            </ssd:ParameterValues>",
                          "          </ssd:ParameterBinding>"]
            lines.append("        </ssd:ParameterBindings>")
        lines.append("      </ssd:Component>")
    lines.append("    </ssd:Elements>")
    if connections:
        lines.append("    <ssd:Connections>")
        for c in connections:
            (se, sc), (ee, ec) = _split(c.start), _split(c.end)
            attrs = (f" startElement={quoteattr(se)}" if se else "") + \
                f" startConnector={quoteattr(sc)}" + \
                (f" endElement={quoteattr(ee)}" if ee else "") + f" endConnector={quoteattr(ec)}"
            lines.append(f"      <ssd:Connection{attrs}/>")
        lines.append("    </ssd:Connections>")
    lines.append("  </ssd:System>")
    lines.append("</ssd:SystemStructureDescription>")
    return "\n".join(lines) + "\n", files


def write_ssp(
    path: str | Path,
    name: str,
    components: Sequence[ComponentSpec],
    connections: Sequence[ConnectionSpec],
    connectors: Sequence[ConnectorSpec] = (),
    *,
    parameter_files: bool = False,
) -> Path:
    """Write the SSP archive ``path`` (``SystemStructure.ssd`` + ``resources/``),
    atomically and reproducibly.

    Returns
    -------
    Path
        ``path``.
    """
    path = Path(path)
    names = [c.name for c in components]
    if len(set(names)) != len(names):
        raise ConfigError(f"{path}: component names used twice: {', '.join(names)}")
    ssd, files = ssd_text(name, components, connections, connectors,
                          parameter_files=parameter_files)
    members = {"SystemStructure.ssd": ssd.encode(), **{k: v.encode() for k, v in files.items()}}
    for comp in components:
        members[f"resources/{Path(comp.fmu).name}"] = Path(comp.fmu).read_bytes()
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as tmp, zipfile.ZipFile(tmp, "w") as zf:
        for member in sorted(members):
            info = zipfile.ZipInfo(member, date_time=_ZIP_DATE)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.create_system = 3
            info.external_attr = 0o644 << 16
            zf.writestr(info, members[member], compresslevel=9)
    return path
