"""Files a user opens: VTK PolyData for ParaView, a ParaView time collection, CSV time series.

- :func:`write_particles_vtk`: spheres as VTK XML PolyData (``.vtp``), one vertex cell per
  particle, with ``radius`` and any per-particle arrays as point data (use ParaView's "Point
  Gaussian" representation or a sphere Glyph scaled by ``radius``).
- :func:`write_mesh_vtk`: a triangle surface (bucket, walls) as ``.vtp`` with per-face arrays.
- :func:`write_pvd`: a ParaView ``.pvd`` collection that lists frames with their times, s.
- :class:`TimeSeriesCsv`: rows of named scalars appended to a CSV, flushed each row, resumable.

The ``.vtp`` files follow the VTK XML format version 1.0 (``header_type="UInt64"``, little
endian). Arrays are inline ``DataArray`` elements, either ``binary`` (base64 of an 8-byte
little-endian byte count followed by the raw little-endian values, uncompressed) or ``ascii``.
Files are written to a temporary name and renamed, so a reader never sees half a frame.
Only numpy and the standard library are used.
"""

from __future__ import annotations

import base64
import math
import struct
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from pathlib import Path
from types import TracebackType

import numpy as np

from dragline_sim.errors import ConfigError, MeshError
from dragline_sim.files import atomic_path, write_bytes

__all__ = ["TimeSeriesCsv", "write_mesh_vtk", "write_particles_vtk", "write_pvd"]

_VTK_TYPES = {
    "f4": "Float32", "f8": "Float64",
    "i1": "Int8", "i2": "Int16", "i4": "Int32", "i8": "Int64",
    "u1": "UInt8", "u2": "UInt16", "u4": "UInt32", "u8": "UInt64",
}  # fmt: skip
_ENCODINGS = ("binary", "ascii")


def _data_array(
    parent: ET.Element, values: np.ndarray, name: str | None, encoding: str
) -> ET.Element:
    """Append a ``DataArray`` holding ``values`` (N,) or (N, k); bool is stored as UInt8."""
    arr = np.asarray(values)
    if arr.dtype == np.bool_:
        arr = arr.astype(np.uint8)
    vtk_type = _VTK_TYPES.get(f"{arr.dtype.kind}{arr.dtype.itemsize}")
    if vtk_type is None:
        raise ConfigError(f"array {name!r}: dtype {arr.dtype} cannot go to VTK; use floats or ints")
    arr = np.ascontiguousarray(arr, dtype=arr.dtype.newbyteorder("<"))
    attrs = {"type": vtk_type}
    if name is not None:
        attrs["Name"] = name
    attrs["NumberOfComponents"] = str(1 if arr.ndim == 1 else arr.shape[1])
    attrs["format"] = encoding
    element = ET.SubElement(parent, "DataArray", attrs)
    if encoding == "binary":
        raw = arr.tobytes()
        element.text = base64.b64encode(struct.pack("<Q", len(raw)) + raw).decode("ascii")
    else:
        fmt = "%.17g" if arr.dtype.kind == "f" else "%d"
        element.text = " ".join(fmt % v for v in arr.ravel().tolist())
    return element


def _check_arrays(
    data: Mapping[str, np.ndarray] | None, n: int, what: str
) -> dict[str, np.ndarray]:
    """Validate per-point or per-cell arrays: each (n,) or (n, k), names unique and non-empty."""
    checked: dict[str, np.ndarray] = {}
    for name, values in (data or {}).items():
        arr = np.asarray(values)
        if not isinstance(name, str) or not name.strip():
            raise ConfigError(f"{what} array names must be non-empty strings, got {name!r}")
        if arr.ndim not in (1, 2) or arr.shape[0] != n or (arr.ndim == 2 and arr.shape[1] < 1):
            raise ConfigError(
                f"{what} array {name!r} must have shape ({n},) or ({n}, k), got {arr.shape}"
            )
        checked[name] = arr
    return checked


def _write_xml(path: str | Path, root: ET.Element) -> None:
    """Write ``root`` as an XML file, atomically (temporary file in the same folder, renamed)."""
    target = Path(path)
    ET.indent(root)
    try:
        with atomic_path(target) as tmp:
            ET.ElementTree(root).write(tmp, encoding="utf-8", xml_declaration=True)
    except OSError as err:
        raise ConfigError(f"cannot write {target}: {err.strerror}") from err


def _polydata(path: str | Path, points: np.ndarray, encoding: str) -> tuple[ET.Element, ET.Element]:
    """(VTKFile root, Piece) for ``points`` (M, 3); checks the suffix and the encoding."""
    if Path(path).suffix != ".vtp":
        raise ConfigError(
            f"{path}: VTK XML PolyData files must end in .vtp (ParaView picks "
            "the reader by extension)"
        )
    if encoding not in _ENCODINGS:
        raise ConfigError(f"encoding must be one of {_ENCODINGS}, got {encoding!r}")
    root = ET.Element(
        "VTKFile", type="PolyData", version="1.0", byte_order="LittleEndian", header_type="UInt64"
    )
    piece = ET.SubElement(ET.SubElement(root, "PolyData"), "Piece", NumberOfPoints=str(len(points)))
    _data_array(ET.SubElement(piece, "Points"), points, None, encoding)
    return root, piece


def write_particles_vtk(
    path: str | Path,
    position: np.ndarray,
    radius: np.ndarray,
    point_data: Mapping[str, np.ndarray] | None = None,
    encoding: str = "binary",
) -> None:
    """Write spheres as a ``.vtp`` file: one point and one vertex cell per particle.

    Args:
        path: output file, must end in ``.vtp``.
        position: (N, 3) centres, m.
        radius: (N,) radii, m; stored as point array ``radius`` (the active scalars).
        point_data: more per-particle arrays, each (N,) or (N, k), e.g. ``{"velocity": v}``
            (m/s); float, int or bool.
        encoding: ``"binary"`` (base64, compact) or ``"ascii"``.

    Raises:
        ConfigError: bad shapes, names, dtypes or file name, or the file cannot be written.
    """
    pos = np.asarray(position, dtype=np.float64)
    n = pos.shape[0] if pos.ndim == 2 else -1
    if pos.shape != (n, 3):
        raise ConfigError(f"position must have shape (N, 3), got {pos.shape}")
    arrays = _check_arrays({"radius": np.asarray(radius, dtype=np.float64)}, n, "particle")
    extra = _check_arrays(point_data, n, "particle")
    if "radius" in extra:
        raise ConfigError("point_data must not hold 'radius': it comes from the radius argument")
    arrays.update(extra)
    root, piece = _polydata(path, pos, encoding)
    piece.set("NumberOfVerts", str(n))
    for key in ("NumberOfLines", "NumberOfStrips", "NumberOfPolys"):
        piece.set(key, "0")
    data = ET.SubElement(piece, "PointData", Scalars="radius")
    for name, values in arrays.items():
        _data_array(data, values, name, encoding)
    verts = ET.SubElement(piece, "Verts")
    _data_array(verts, np.arange(n, dtype=np.int64), "connectivity", encoding)
    _data_array(verts, np.arange(1, n + 1, dtype=np.int64), "offsets", encoding)
    _write_xml(path, root)


def write_mesh_vtk(
    path: str | Path,
    vertices: np.ndarray,
    faces: np.ndarray,
    cell_data: Mapping[str, np.ndarray] | None = None,
    encoding: str = "binary",
) -> None:
    """Write a triangle mesh as a ``.vtp`` file.

    Args:
        path: output file, must end in ``.vtp``.
        vertices: (V, 3) vertex positions, m.
        faces: (F, 3) integer vertex indices of each triangle, 0-based.
        cell_data: per-face arrays, each (F,) or (F, k), e.g. ``{"pressure_pa": p}``.
        encoding: ``"binary"`` or ``"ascii"``.

    Raises:
        MeshError: faces of the wrong shape or type, or indices outside ``0..V-1``.
        ConfigError: bad cell arrays or file name.
    """
    verts = np.asarray(vertices, dtype=np.float64)
    tris = np.asarray(faces)
    if verts.ndim != 2 or verts.shape[1] != 3:
        raise MeshError(f"vertices must have shape (V, 3), got {verts.shape}")
    if tris.ndim != 2 or tris.shape[1] != 3 or (tris.size and tris.dtype.kind not in "iu"):
        raise MeshError(
            f"faces must be an integer array of shape (F, 3), got {tris.shape} {tris.dtype}"
        )
    if tris.size and (tris.min() < 0 or tris.max() >= len(verts)):
        bad = int(np.flatnonzero(np.any((tris < 0) | (tris >= len(verts)), axis=1))[0])
        raise MeshError(
            f"face {bad} = {tris[bad].tolist()} refers to a vertex outside 0..{len(verts) - 1}"
        )
    arrays = _check_arrays(cell_data, len(tris), "face")
    root, piece = _polydata(path, verts, encoding)
    for key in ("NumberOfVerts", "NumberOfLines", "NumberOfStrips"):
        piece.set(key, "0")
    piece.set("NumberOfPolys", str(len(tris)))
    data = ET.SubElement(piece, "CellData")
    for name, values in arrays.items():
        _data_array(data, values, name, encoding)
    polys = ET.SubElement(piece, "Polys")
    _data_array(polys, tris.astype(np.int64).ravel(), "connectivity", encoding)
    _data_array(polys, 3 * np.arange(1, len(tris) + 1, dtype=np.int64), "offsets", encoding)
    _write_xml(path, root)


def write_pvd(path: str | Path, entries: Sequence[tuple[float, str]]) -> None:
    """Write a ParaView collection (``.pvd``) of ``(time_s, filename)`` frames.

    ``filename`` is relative to the ``.pvd`` file's folder. Rewrite the collection after each
    frame to watch a run live; it is replaced atomically.
    """
    if Path(path).suffix != ".pvd":
        raise ConfigError(f"{path}: a ParaView collection file must end in .pvd")
    root = ET.Element("VTKFile", type="Collection", version="0.1", byte_order="LittleEndian")
    collection = ET.SubElement(root, "Collection")
    for k, (time_s, filename) in enumerate(entries):
        if not math.isfinite(float(time_s)) or not str(filename):
            raise ConfigError(
                f"pvd entry {k}: need a finite time and a file name, got {(time_s, filename)!r}"
            )
        ET.SubElement(
            collection,
            "DataSet",
            timestep=repr(float(time_s)),
            group="",
            part="0",
            file=str(filename),
        )
    _write_xml(path, root)


class TimeSeriesCsv:
    """A CSV of named scalar columns, one row per :meth:`append`, flushed after every row.

    If ``path`` exists with the same header, rows are appended (resumed run); a trailing
    partial row left by a crash is dropped first. A different header raises ``ConfigError``.
    Use as a context manager, or call :meth:`close`.
    """

    def __init__(self, path: str | Path, columns: Sequence[str]) -> None:
        self.path = Path(path)
        self.columns = tuple(columns)
        bad = [c for c in self.columns if not c or any(ch in c for ch in ',"\n\r')]
        if not self.columns or bad or len(set(self.columns)) != len(self.columns):
            raise ConfigError(
                f"columns must be unique, non-empty names without commas, quotes or "
                f"newlines; got {list(self.columns)}"
            )
        header = ",".join(self.columns)
        try:
            if self.path.exists() and self.path.stat().st_size > 0:
                self._prepare_resume(header)
                self._file = open(self.path, "a", encoding="utf-8", newline="")
            else:
                self._file = open(self.path, "w", encoding="utf-8", newline="")
                self._file.write(header + "\n")
                self._file.flush()
        except OSError as err:
            raise ConfigError(f"cannot open time series {self.path}: {err.strerror}") from err

    def _prepare_resume(self, header: str) -> None:
        data = self.path.read_bytes()
        existing = data.split(b"\n", 1)[0].decode("utf-8", "replace").rstrip("\r")
        if existing != header:
            raise ConfigError(
                f"{self.path} already exists with columns [{existing}], but this run writes "
                f"[{header}]; choose another output path or move the old file away"
            )
        if data.endswith(b"\n"):
            return
        # a partial row left when a run was killed (or the header's newline missing): the
        # complete prefix replaces the file atomically, never cut in place
        cut = data.rfind(b"\n")
        write_bytes(self.path, data + b"\n" if cut < 0 else data[: cut + 1])

    def append(self, values: Mapping[str, float | int | bool]) -> None:
        """Write one row; ``values`` maps exactly the columns to numbers (Python or numpy scalars).

        Integers and bools are written as integers, floats with the shortest exact repr.
        """
        missing = [c for c in self.columns if c not in values]
        extra = sorted(set(values) - set(self.columns))
        if missing or extra:
            raise ConfigError(f"{self.path}: row is missing {missing} / has unknown {extra}")
        cells = []
        for c in self.columns:
            v = np.asarray(values[c])
            if v.ndim != 0 or v.dtype.kind not in "biuf":
                raise ConfigError(f"{self.path}: column {c!r} needs a number, got {values[c]!r}")
            cells.append(repr(float(v)) if v.dtype.kind == "f" else str(int(v)))
        self._file.write(",".join(cells) + "\n")
        self._file.flush()

    def close(self) -> None:
        self._file.close()

    def __enter__(self) -> TimeSeriesCsv:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()
