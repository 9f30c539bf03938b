"""Read an SSP 1.0 system (``.ssp`` archive, or a ``SystemStructure.ssd`` beside its FMUs).

What is read (SSP 1.0, ``SystemStructure.ssd``): the flat ``<ssd:System>``'s connectors,
its ``<ssd:Component>`` elements of type ``application/x-fmu-sharedlibrary`` with their
connectors (name, kind, type ``ssc:Real`` / ``Integer`` / ``Boolean`` / ``String`` and
unit), the ``<ssd:Connections>``, and parameter bindings of components and of the
system (inline ``<ssd:ParameterValues>`` or ``.ssv`` files given by ``source``,
``prefix`` honoured). What is refused by name: nested systems, signal dictionaries,
parameter mappings, connection transformations, sources outside the SSP.

The archive passes the same checks as an FMU (:mod:`ilc_cosim.plants.archive`: paths
that escape, symlinks, zip bombs, ...) before it is extracted; the XML files are refused
with a DTD. Each component FMU is checked again when it is opened.
"""

from __future__ import annotations

import hashlib
import shutil
import zipfile
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath
from urllib.parse import unquote, urlparse
from xml.etree import ElementTree

from ilc_cosim.exceptions import ConfigError, FmuError
from ilc_cosim.plants.archive import ArchiveLimits, safe_extract

__all__ = ["SspConnector", "SspComponent", "SspConnection", "SystemDescription", "read_ssp",
           "open_ssp", "SSD_NAME"]

SSD_NAME = "SystemStructure.ssd"
_NS = {
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
}
_TYPES = ("Real", "Integer", "Boolean", "String", "Enumeration", "Binary")
_FMU_TYPE = "application/x-fmu-sharedlibrary"
_MAX_XML = 50_000_000


@dataclass(frozen=True)
class SspConnector:
    """A connector: ``kind`` (input, output, parameter, ...), SSP type and unit (None if
    the SSD does not say)."""

    name: str
    kind: str
    type: str | None = None
    unit: str | None = None


@dataclass(frozen=True)
class SspComponent:
    """An FMU component: its name, ``source`` as written, the resolved FMU ``path``, its
    connectors and bound parameter values."""

    name: str
    source: str
    path: Path
    connectors: tuple[SspConnector, ...]
    parameters: dict[str, float] = field(default_factory=dict)

    def connector(self, name: str) -> SspConnector | None:
        """The connector ``name``, or None."""
        return next((c for c in self.connectors if c.name == name), None)


@dataclass(frozen=True)
class SspConnection:
    """``start_element.start_connector -> end_element.end_connector`` (element None: a
    connector of the system itself)."""

    start_element: str | None
    start_connector: str
    end_element: str | None
    end_connector: str

    @property
    def start(self) -> str:
        """``"element.connector"`` (or the system connector's name)."""
        return _label(self.start_element, self.start_connector)

    @property
    def end(self) -> str:
        """``"element.connector"`` (or the system connector's name)."""
        return _label(self.end_element, self.end_connector)


def _label(element: str | None, connector: str) -> str:
    return f"{element}.{connector}" if element else connector


@dataclass(frozen=True)
class SystemDescription:
    """A parsed SSP system.

    Attributes
    ----------
    path : Path
        The ``.ssp`` archive or ``.ssd`` file read.
    name : str
        The system's name.
    connectors : tuple of SspConnector
        Connectors of the system itself.
    components : tuple of SspComponent
        FMU components, in document order.
    connections : tuple of SspConnection
        Connections, in document order.
    sha256 : str
        SHA-256 of the ``.ssp`` file (or of the ``.ssd``).
    """

    path: Path
    name: str
    connectors: tuple[SspConnector, ...]
    components: tuple[SspComponent, ...]
    connections: tuple[SspConnection, ...]
    sha256: str

    def component(self, name: str) -> SspComponent | None:
        """The component ``name``, or None."""
        return next((c for c in self.components if c.name == name), None)


def _q(tag: str) -> str:
    prefix, local = tag.split(":")
    return f"{{{_NS[prefix]}}}{local}"


def _parse_xml(data: bytes, where: str) -> ElementTree.Element:
    if len(data) > _MAX_XML:
        raise ConfigError(f"{where}: {len(data)} bytes; the limit is {_MAX_XML}")
    if b"<!DOCTYPE" in data or b"<!ENTITY" in data:
        raise ConfigError(f"{where}: declares a DTD or entities; refused "
                          "(entity-expansion attacks)")
    try:
        return ElementTree.fromstring(data)
    except ElementTree.ParseError as exc:
        raise ConfigError(f"{where}: not well-formed XML: {exc}") from exc


def _resolve(base: Path, source: str, where: str) -> Path:
    """A relative ``source`` URI inside ``base``; anything else is refused."""
    url = urlparse(source)
    if url.scheme not in ("", "file") or url.netloc or source.startswith("/"):
        raise ConfigError(f"{where}: source {source!r} is not a relative path inside the "
                          "system; refused")
    parts = PurePosixPath(unquote(url.path)).parts
    if ".." in parts or not parts:
        raise ConfigError(f"{where}: source {source!r} leaves the system's folder; refused")
    return base.joinpath(*parts)


def _connectors(element: ElementTree.Element, where: str) -> tuple[SspConnector, ...]:
    out = []
    for c in element.findall("ssd:Connectors/ssd:Connector", _NS):
        name, kind = c.get("name"), c.get("kind")
        if not name or not kind:
            raise ConfigError(f"{where}: a connector without name or kind")
        ctype = unit = None
        for t in _TYPES:
            typed = c.find(f"ssc:{t}", _NS)
            if typed is not None:
                ctype, unit = t, typed.get("unit")
        out.append(SspConnector(name, kind, ctype, unit))
    names = [c.name for c in out]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ConfigError(f"{where}: connector {dup[0]!r} declared twice")
    return tuple(out)


def _parameter_set(root: ElementTree.Element, prefix: str, where: str) -> dict[str, float]:
    values: dict[str, float] = {}
    for p in root.findall("ssv:Parameters/ssv:Parameter", _NS):
        name = p.get("name") or ""
        if prefix:
            if not name.startswith(prefix):
                continue  # SSP: only names with the binding's prefix apply
            name = name[len(prefix):]
        value = None
        for t in ("Real", "Integer", "Boolean"):
            typed = p.find(f"ssv:{t}", _NS)
            if typed is not None:
                text = typed.get("value", "")
                try:
                    value = (float(text in ("true", "1")) if t == "Boolean" else float(text))
                except ValueError:
                    raise ConfigError(f"{where}: parameter {name!r}: expected a number, "
                                      f"got {text!r}") from None
        if value is None:
            raise ConfigError(f"{where}: parameter {name!r} is not Real, Integer or Boolean "
                              "(other types are not supported)")
        values[name] = value
    return values


def _bindings(element: ElementTree.Element, base: Path, where: str) -> dict[str, float]:
    values: dict[str, float] = {}
    for b in element.findall("ssd:ParameterBindings/ssd:ParameterBinding", _NS):
        if b.find("ssd:ParameterMapping", _NS) is not None:
            raise ConfigError(f"{where}: parameter mappings (ssd:ParameterMapping) are not "
                              "supported")
        if b.get("sourceBase", "SSD") != "SSD":
            raise ConfigError(f"{where}: parameter binding with sourceBase="
                              f"{b.get('sourceBase')!r} is not supported (expected 'SSD')")
        prefix = b.get("prefix", "")
        source = b.get("source")
        if source is not None:
            path = _resolve(base, source, where)
            if not path.is_file():
                raise ConfigError(f"{where}: parameter file {source!r} is missing")
            root = _parse_xml(path.read_bytes(), f"{where}: {source}")
            values.update(_parameter_set(root, prefix, f"{where}: {source}"))
        for s in b.findall("ssd:ParameterValues/ssv:ParameterSet", _NS):
            values.update(_parameter_set(s, prefix, where))
    return values


def read_ssp(path: str | Path, directory: Path | None = None) -> SystemDescription:
    """Parse the system of ``path``.

    Parameters
    ----------
    path : path-like
        A ``.ssd`` file (FMUs resolved beside it) or the ``.ssp`` archive whose
        extracted contents are in ``directory``.
    directory : Path or None
        Where the archive was extracted (:func:`open_ssp` does that safely).

    Raises
    ------
    ConfigError
        For malformed or unsupported content, naming the file and element.
    """
    path = Path(path)
    ssd = (directory / SSD_NAME) if directory is not None else path
    base = ssd.parent
    where = str(path)
    if not ssd.is_file():
        raise ConfigError(f"{where}: no {SSD_NAME} in the system")
    root = _parse_xml(ssd.read_bytes(), where)
    if root.tag != _q("ssd:SystemStructureDescription"):
        raise ConfigError(f"{where}: not an SSP system structure description "
                          f"(root element {root.tag!r})")
    if not str(root.get("version", "")).startswith("1."):
        raise ConfigError(f"{where}: SSP version {root.get('version')!r}; expected 1.x")
    system = root.find("ssd:System", _NS)
    if system is None:
        raise ConfigError(f"{where}: no ssd:System element")
    if system.find("ssd:Elements/ssd:System", _NS) is not None:
        raise ConfigError(f"{where}: nested systems are not supported (flatten the system)")
    if system.find("ssd:Elements/ssd:SignalDictionaryReference", _NS) is not None:
        raise ConfigError(f"{where}: signal dictionaries are not supported")
    components = []
    system_values = _bindings(system, base, f"{where}: system")
    for c in system.findall("ssd:Elements/ssd:Component", _NS):
        name, source = c.get("name") or "", c.get("source") or ""
        cwhere = f"{where}: component {name!r}"
        if not name or "." in name:
            raise ConfigError(f"{cwhere}: expected a component name without '.'")
        if c.get("type", _FMU_TYPE) != _FMU_TYPE:
            raise ConfigError(f"{cwhere}: type {c.get('type')!r}; only FMUs "
                              f"({_FMU_TYPE}) are supported")
        fmu = _resolve(base, source, cwhere)
        if not fmu.is_file():
            raise ConfigError(f"{cwhere}: its FMU {source!r} is missing")
        params = _bindings(c, base, cwhere)
        components.append(SspComponent(name, source, fmu, _connectors(c, cwhere), params))
    names = [c.name for c in components]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ConfigError(f"{where}: component {dup[0]!r} declared twice")
    for key, value in system_values.items():  # system-level bindings name element.param
        element, dot, pname = key.partition(".")
        comp = next((c for c in components if c.name == element), None)
        if not dot or comp is None:
            raise ConfigError(f"{where}: system parameter {key!r} names no component "
                              f"({', '.join(names)})")
        comp.parameters.setdefault(pname, value)  # the component's own binding wins
    connections = []
    for c in system.findall("ssd:Connections/ssd:Connection", _NS):
        conn = SspConnection(c.get("startElement"), c.get("startConnector") or "",
                             c.get("endElement"), c.get("endConnector") or "")
        if len(c.findall("*")) and any(child.tag.endswith("Transformation") for child in c):
            raise ConfigError(f"{where}: connection {conn.start} -> {conn.end}: "
                              "transformations are not supported")
        connections.append(conn)
    data = path.read_bytes()
    return SystemDescription(path=path, name=system.get("name") or path.stem,
                             connectors=_connectors(system, f"{where}: system"),
                             components=tuple(components), connections=tuple(connections),
                             sha256=hashlib.sha256(data).hexdigest())


def open_ssp(
    path: str | Path, limits: ArchiveLimits | None = None
) -> tuple[SystemDescription, Path | None]:
    """Check and extract ``path`` (``.ssp``) or read it in place (``.ssd``).

    Returns
    -------
    (SystemDescription, Path or None)
        The system and the extraction folder to delete after use (None for an ``.ssd``).

    Raises
    ------
    ConfigError
        If the file is missing, not an SSP, or malformed.
    FmuError
        If the archive is hostile (the checks of :mod:`ilc_cosim.plants.archive`).
    """
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"{path}: no such SSP file")
    if path.suffix.lower() == ".ssd":
        return read_ssp(path), None
    if not zipfile.is_zipfile(path):
        raise ConfigError(f"{path}: not an SSP (neither a zip archive nor an .ssd file)")
    try:
        directory = safe_extract(path, limits, prefix="ilc_ssp_")
    except FmuError as exc:
        raise FmuError(f"SSP archive refused: {exc}") from exc
    try:
        return read_ssp(path, directory), directory
    except BaseException:
        shutil.rmtree(directory, ignore_errors=True)
        raise
