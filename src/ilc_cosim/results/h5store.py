"""The signal store of a run directory: one HDF5 file, ``run.h5``, appended trial by trial.

Why HDF5 (h5py) and not Zarr: a run is one file (easy to copy, attach, delete), which
MATLAB (``h5read``), Julia (HDF5.jl), HDF View and h5py read without ilc-cosim; datasets
are chunked and resizable, so trials are appended as they end, one trial's signals is
one chunk per field, and readers load one trial or one signal without the rest.

Layout (``(n_samples, n_signals)`` per trial, as everywhere in ilc-cosim)::

    /t, /r, /rd                       time grid (s) and reference (values, rates)
    /laws/<law>/committed   (2,)      complete trials and stored signal rows: the commit
    /laws/<law>/metrics     (capacity, 2 n_ref + 3 n_in)  one row per trial: max_abs_error
                            and rms_error per reference signal, peak_abs, start_abs and
                            rms_input per input (attribute ``columns`` names them)
    /laws/<law>/notes       (capacity, 2)         nonfinite, failure (UTF-8, "" = none)
    /laws/<law>/iteration   (rows,)               trial number of each stored signal row
    /laws/<law>/y, u, u_ff, e, de, kp, kd  (rows, n_samples, n_signals)  chunk = 1 trial
    /laws/<law>/next_input  (2, n_samples, n_in)  stored input of the next trial (slot k % 2)
    /laws/<law>/verdict     (1,)                  JSON of the verdict once the law ended

While a run is written, the datasets grow in blocks of rows, so they may have more rows
than ``committed`` says: metric rows past ``committed[0]`` and signal rows past
``committed[1]`` (their ``iteration`` is 0, or a trial not yet committed) are ignored by
every reader and trimmed when the run is closed or resumed. Names of the signals are
attributes of the root (``output_names``, ``input_names``, ``reference_names``).

**Crash safety.** The file is written in HDF5's single-writer/multiple-reader (SWMR)
mode: metadata reaches the file in dependency order, so the file on disk is valid at
every moment and may be read while it is written (h5py's and HDF5's documented SWMR
guarantee, which also holds when the writer dies). Per trial the writer writes the
metrics, the signals and the next input, flushes, then writes ``committed`` and flushes
again. A process killed at any moment therefore leaves every complete trial readable;
an incomplete trial is ignored on read and overwritten on resume. (A killed SWMR writer
leaves HDF5's "file open for writing" flags set in the superblock: ilc-cosim's readers
open the file in SWMR read mode and are not affected; resuming clears the flags, as
``h5clear -s run.h5`` does, which other tools need before they open such a file.) The
guarantee is against the process dying; data still in the operating system's cache is
lost if the machine loses power.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    import h5py

from ilc_cosim.exceptions import ConfigError

__all__ = ["FIELDS", "STORE_FILE", "StoreLayout", "StoreWriter", "open_store", "committed",
           "read_progress", "kept_iterations", "read_trial", "read_column"]

STORE_FILE = "run.h5"
FORMAT = "ilc-cosim-store/1"
FIELDS = ("y", "u", "u_ff", "e", "de", "kp", "kd")
_METRIC_REF = ("max_abs_error", "rms_error")
_METRIC_IN = ("peak_abs", "start_abs", "rms_input")
#: per-trial columns of the learning itself: ||u_ff,k+1 - u_ff,k||_2 and the samples at
#: an actuator limit (:class:`~ilc_cosim.master.metrics.TrialMetrics`)
_METRIC_LEARN = ("input_change", "saturated")
_TEXT = np.dtype("S1024")
_BLOCK = 64  # metric rows added at a time (one chunk)
_ROWS = 16  # signal rows added at a time (a resize costs ~20 us per dataset)


def _h5py():
    try:
        import h5py
    except ImportError as exc:  # pragma: no cover - a declared dependency
        raise ConfigError("the run store needs h5py (pip install 'h5py>=3.10')") from exc
    return h5py


def open_store(path: str | Path, *, swmr: bool = True) -> h5py.File:
    """Open ``run.h5`` for reading (SWMR read mode: works while it is being written and
    after its writer was killed). A complete run is best opened with ``swmr=False``: HDF5
    then checks the file's size against its superblock and refuses a truncated file at
    once, where a SWMR reader tolerates (and retries on) an end that is still growing.

    Raises
    ------
    ConfigError
        Naming the file, if it cannot be opened.
    """
    h5py = _h5py()
    try:
        return h5py.File(path, "r", libver="latest", swmr=swmr, locking=False)
    except OSError as exc:
        raise ConfigError(f"{path}: unreadable or corrupt run file (cannot open the run "
                          f"store: {exc}); rerun the experiment to rewrite it") from None


def committed(f: h5py.File, law: str) -> int:
    """Number of complete trials of ``law`` in the open store ``f``."""
    return int(f[f"laws/{law}/committed"][0])


def _rows(g) -> int:
    """Committed signal rows of a law's group."""
    return int(g["committed"][1])


@dataclass(frozen=True)
class StoreLayout:
    """Sizes and names of a store: what :meth:`StoreWriter.create` needs besides data."""

    laws: tuple[str, ...]
    output_names: tuple[str, ...]
    input_names: tuple[str, ...]
    reference_names: tuple[str, ...]

    def widths(self) -> dict[str, int]:
        """Columns of each signal field."""
        n_y, n = len(self.output_names), len(self.input_names)
        return {"y": n_y, **{f: n for f in FIELDS[1:]}}


class StoreWriter:
    """Appends the trials of every law to ``run.h5`` (see the module docstring).

    Use :meth:`create` for a new run and :meth:`reopen` to continue one.
    """

    def __init__(self, f: h5py.File) -> None:
        self._f = f
        self._laws = {name: f[f"laws/{name}"] for name in f["laws"]}
        # dataset handles looked up once (an h5py path lookup costs ~0.1 ms)
        self._ds = {name: {key: g[key] for key in g} for name, g in self._laws.items()}
        self._n_kept = {name: _rows(g) for name, g in self._laws.items()}
        self._committed = {name: int(g["committed"][0]) for name, g in self._laws.items()}
        self._cap = {name: int(g["metrics"].shape[0]) for name, g in self._laws.items()}
        self._rows_cap = {name: int(g["iteration"].shape[0]) for name, g in self._laws.items()}
        f.swmr_mode = True

    @classmethod
    def create(cls, path: Path, layout: StoreLayout, t: np.ndarray, r: np.ndarray,
               rd: np.ndarray) -> StoreWriter:
        """Create ``path`` with every dataset (built under a temporary name, then renamed,
        so no reader sees a half-built file) and open it for appending."""
        h5py = _h5py()
        tmp = path.with_name(f".{path.name}.tmp")
        n_samples = len(t)
        columns = [f"{k}:{n}" for k in _METRIC_REF for n in layout.reference_names] + [
            f"{k}:{n}" for k in _METRIC_IN for n in layout.input_names] + [
            f"{k}:all" for k in _METRIC_LEARN]
        with h5py.File(tmp, "w", libver="latest", locking="best-effort") as f:
            f.attrs["format"] = FORMAT
            for key in ("output_names", "input_names", "reference_names"):
                f.attrs[key] = list(getattr(layout, key))
            f.create_dataset("t", data=t)
            f.create_dataset("r", data=r)
            f.create_dataset("rd", data=rd)
            n_in = len(layout.input_names)
            for name in layout.laws:
                g = f.create_group(f"laws/{name}")
                g.create_dataset("committed", data=np.zeros(2, dtype=np.int64))
                m = g.create_dataset("metrics", (0, len(columns)), maxshape=(None, len(columns)),
                                     chunks=(_BLOCK, len(columns)), dtype="f8")
                m.attrs["columns"] = columns
                g.create_dataset("notes", (0, 2), maxshape=(None, 2), chunks=(_BLOCK, 2),
                                 dtype=_TEXT)
                g.create_dataset("iteration", (0,), maxshape=(None,), chunks=(_BLOCK,),
                                 dtype=np.int64)
                for fld, width in layout.widths().items():
                    g.create_dataset(fld, (0, n_samples, width),
                                     maxshape=(None, n_samples, width),
                                     chunks=(1, n_samples, width), dtype="f8")
                g.create_dataset("next_input", (2, n_samples, n_in),
                                 chunks=(1, n_samples, n_in), dtype="f8")
                g.create_dataset("verdict", (1,), dtype=_TEXT)
        tmp.replace(path)
        return cls.reopen(path)

    @classmethod
    def reopen(cls, path: Path, drop_last_kept: dict[str, bool] | None = None) -> StoreWriter:
        """Open an existing store for appending: drop incomplete rows (and, where
        ``drop_last_kept[law]``, the last kept signal row), then switch to SWMR.

        The caller guarantees that no other process writes the store (the run
        directory's lock), so the "open for writing" flags a killed writer left are
        cleared first.
        """
        h5py = _h5py()
        try:
            _clear_status_flags(path)
            f = h5py.File(path, "a", libver="latest", locking="best-effort")
        except OSError as exc:
            raise ConfigError(f"{path}: cannot open the run store to write: {exc}") from None
        if f.attrs.get("format") != FORMAT:
            f.close()
            raise ConfigError(f"{path}: not an ilc-cosim run store (format "
                              f"{f.attrs.get('format')!r}, expected {FORMAT!r})")
        for name in f["laws"]:
            g = f[f"laws/{name}"]
            k, keep = (int(v) for v in g["committed"][:])
            if keep and (drop_last_kept or {}).get(name) and g["iteration"][keep - 1] == k:
                keep -= 1
            if keep != g["iteration"].shape[0]:
                for key in ("iteration", *FIELDS):
                    g[key].resize(keep, axis=0)
            g["committed"][:] = [k, keep]
        f.flush()
        return cls(f)

    def append(self, law: str, iteration: int, signals: dict[str, np.ndarray] | None,
               metric_row: np.ndarray, notes: tuple[str, str],
               next_input: np.ndarray | None) -> None:
        """Write trial ``iteration`` of ``law`` and commit it (see the module docstring).

        ``signals`` (``FIELDS`` -> C-contiguous float64 array) is None when the trial's
        signals are not kept; ``metric_row`` follows the ``columns`` of ``metrics``.
        Signals go to the file as whole chunks (``H5Dwrite_chunk``: no copy, no cache).
        """
        g = self._ds[law]
        row = iteration - 1
        if row >= self._cap[law]:
            self._cap[law] = row - row % _BLOCK + _BLOCK
            for key in ("metrics", "notes"):
                g[key].resize(self._cap[law], axis=0)
        _write_row(g["metrics"], row, np.ascontiguousarray(metric_row, dtype=float))
        if any(notes):
            g["notes"][row] = [s.encode()[: _TEXT.itemsize] for s in notes]
        if signals is not None:
            m = self._n_kept[law]
            if m >= self._rows_cap[law]:
                self._rows_cap[law] = m + _ROWS
                for key in ("iteration", *FIELDS):
                    g[key].resize(self._rows_cap[law], axis=0)
            for fld in FIELDS:
                g[fld].id.write_direct_chunk((m, 0, 0), _contiguous(signals[fld]))
            _write_row(g["iteration"], m, np.array([iteration], dtype=np.int64))
            self._n_kept[law] = m + 1
        if next_input is not None:
            g["next_input"].id.write_direct_chunk((iteration % 2, 0, 0),
                                                  _contiguous(next_input))
        self._f.flush()
        g["committed"].id.write(h5py_all(), h5py_all(),
                                np.array([iteration, self._n_kept[law]], dtype=np.int64))
        self._f.flush()
        self._committed[law] = iteration

    def set_verdict(self, law: str, verdict: dict) -> None:
        """Record how ``law`` ended (JSON, at most 1 KiB)."""
        text = json.dumps(verdict).encode()
        if len(text) > _TEXT.itemsize:
            verdict = dict(verdict, reason=verdict["reason"][:500])
            text = json.dumps(verdict).encode()[: _TEXT.itemsize]
        self._ds[law]["verdict"][0] = text
        self._f.flush()

    def close(self) -> None:
        """Trim the datasets to the complete trials and close the file."""
        if self._f is None:
            return
        f, self._f = self._f, None
        try:
            for name, g in self._laws.items():
                for keys, n in ((("metrics", "notes"), self._committed[name]),
                                (("iteration", *FIELDS), self._n_kept[name])):
                    if g[keys[0]].shape[0] != n:
                        for key in keys:
                            g[key].resize(n, axis=0)
        finally:
            f.close()


def h5py_all():
    """The HDF5 selection "all" (``H5S_ALL``) for low-level reads and writes."""
    return _h5py().h5s.ALL


def _contiguous(a: np.ndarray) -> np.ndarray:
    return a if a.dtype == np.float64 and a.flags.c_contiguous else np.ascontiguousarray(
        a, dtype=np.float64)


def _write_row(ds, row: int, values: np.ndarray) -> None:
    """Write ``values`` into row ``row`` of the 1-D or 2-D dataset ``ds`` through the
    low-level API (a tenth of the cost of ``ds[row] = values``)."""
    h5py = _h5py()
    space = ds.id.get_space()
    count = (1, *ds.shape[1:])
    space.select_hyperslab((row, *(0 for _ in ds.shape[1:])), count)
    ds.id.write(h5py.h5s.create_simple(count), space, values.reshape(count))


def _clear_status_flags(path: Path) -> None:
    """Clear the file-consistency flags of the superblock (what ``h5clear -s`` does).

    HDF5 File Format Specification, superblock versions 2 and 3: signature (8 bytes),
    version, size of offsets, size of lengths, consistency flags (byte 11), four
    addresses, then the Jenkins lookup3 checksum of all preceding bytes.
    """
    with open(path, "r+b") as fh:
        head = bytearray(fh.read(12))
        if head[:8] != b"\x89HDF\r\n\x1a\n" or head[8] not in (2, 3):
            raise ConfigError(f"{path}: not an HDF5 file with a version 2/3 superblock at 0")
        if head[11] == 0:
            return
        fh.seek(0)
        block = bytearray(fh.read(12 + 4 * head[9] + 4))
        body = block[:-4]
        if _lookup3(bytes(body)) != int.from_bytes(block[-4:], "little"):
            raise ConfigError(f"{path}: superblock checksum mismatch; not clearing its flags")
        body[11] = 0
        fh.seek(0)
        fh.write(bytes(body) + _lookup3(bytes(body)).to_bytes(4, "little"))


def _rot(x: int, k: int) -> int:
    return ((x << k) | (x >> (32 - k))) & 0xFFFFFFFF


def _lookup3(data: bytes) -> int:
    """Bob Jenkins' lookup3 ``hashlittle`` with seed 0: HDF5's metadata checksum."""
    m = 0xFFFFFFFF
    n = len(data)
    a = b = c = (0xDEADBEEF + n) & m
    i = 0
    word = int.from_bytes
    while n - i > 12:
        a = (a + word(data[i:i + 4], "little")) & m
        b = (b + word(data[i + 4:i + 8], "little")) & m
        c = (c + word(data[i + 8:i + 12], "little")) & m
        for x, y, z, k in ((0, 2, 1, 4), (1, 0, 2, 6), (2, 1, 0, 8), (0, 2, 1, 16),
                           (1, 0, 2, 19), (2, 1, 0, 4)):  # lookup3's mix()
            v = [a, b, c]
            v[x] = (v[x] - v[y]) & m
            v[x] ^= _rot(v[y], k)
            v[y] = (v[y] + v[z]) & m
            a, b, c = v
        i += 12
    if n == i:
        return c
    rest = data[i:] + bytes(12 - (n - i))
    a = (a + word(rest[0:4], "little")) & m
    b = (b + word(rest[4:8], "little")) & m
    c = (c + word(rest[8:12], "little")) & m
    for x, y, k in ((2, 1, 14), (0, 2, 11), (1, 0, 25), (2, 1, 16), (0, 2, 4), (1, 0, 14),
                    (2, 1, 24)):  # lookup3's final()
        v = [a, b, c]
        v[x] ^= v[y]
        v[x] = (v[x] - _rot(v[y], k)) & m
        a, b, c = v
    return c


def read_progress(f: h5py.File, law: str) -> tuple[dict[str, np.ndarray], list[tuple[str, str]],
                                        np.ndarray | None, dict | None]:
    """Metric arrays (complete trials), notes, the next input and the verdict of ``law``."""
    g = f[f"laws/{law}"]
    k = int(g["committed"][0])
    table = g["metrics"][:k]
    names = [c.split(":", 1)[0] for c in g["metrics"].attrs["columns"]]
    arrays = {key: table[:, [i for i, n in enumerate(names) if n == key]]
              for key in (*_METRIC_REF, *_METRIC_IN, *_METRIC_LEARN)}
    notes = [(a.decode(errors="replace"), b.decode(errors="replace"))
             for a, b in g["notes"][:k]]
    nxt = g["next_input"][k % 2] if k else None
    raw = g["verdict"][0]
    verdict = json.loads(raw.decode()) if raw else None
    return arrays, notes, nxt, verdict


def kept_iterations(f: h5py.File, law: str) -> np.ndarray:
    """Trial numbers whose full signals are stored (complete trials only)."""
    g = f[f"laws/{law}"]
    return g["iteration"][: _rows(g)]


def read_trial(f: h5py.File, law: str, iteration: int) -> dict[str, np.ndarray]:
    """The stored signals of one trial (``FIELDS`` -> array), reading nothing else.

    Raises
    ------
    KeyError
        If the trial's signals are not stored, naming those that are.
    """
    its = kept_iterations(f, law)
    row = int(np.searchsorted(its, iteration))
    if row >= len(its) or its[row] != iteration:
        shown = ", ".join(map(str, its[:12])) + (" ..." if len(its) > 12 else "")
        raise KeyError(f"law {law!r}: the signals of trial {iteration} are not stored "
                       f"(stored: {shown or 'none'})")
    g = f[f"laws/{law}"]
    return {fld: g[fld][row] for fld in FIELDS}


def read_column(f: h5py.File, law: str, fld: str, column: int) -> tuple[np.ndarray, np.ndarray]:
    """One signal column of every stored trial: ``(iterations, array (n_kept, n_samples))``."""
    its = kept_iterations(f, law)
    return its, f[f"laws/{law}/{fld}"][: len(its), :, column]
