"""Particle packings and their files: CSV, LAMMPS/LIGGGHTS dump and data files.

A :class:`Packing` is a frozen set of sphere arrays in SI units. Readers and writers:

- CSV (``read_csv`` / ``write_csv``): a required header line naming the columns, in any order:
  ``x,y,z,radius`` (m) required; ``vx,vy,vz`` (m/s, all three or none), ``density`` (kg/m^3) and
  ``id`` (integer) optional; other columns are ignored. Lines starting with ``#`` are comments;
  ``# time_s=<s>``, ``# box_lo=<x> <y> <z>`` and ``# box_hi=...`` comments (m) set those fields.
- LAMMPS/LIGGGHTS ``dump custom`` text (``read_lammps_dump`` / ``write_lammps_dump``), e.g. from
  ``dump d all custom 1000 post/dump*.liggghts id type x y z vx vy vz radius density``.
  The file is assumed to be in SI units (LIGGGHTS ``units si``).
- LAMMPS data file for ``atom_style sphere`` (``write_lammps_data``) for LIGGGHTS ``read_data``.

:func:`read_packing` picks the reader from the file name or content. Every problem with a file
raises :class:`~dragline_sim.errors.PackingFileError` naming the file and line.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TextIO

import numpy as np

from dragline_sim.errors import PackingFileError
from dragline_sim.files import atomic_path

__all__ = [
    "Packing",
    "read_csv",
    "read_lammps_dump",
    "read_packing",
    "write_csv",
    "write_lammps_data",
    "write_lammps_dump",
]

_FLOAT = "%.17g"
_BOX_KEYS = ("box_lo", "box_hi")


@dataclass(frozen=True, eq=False)
class Packing:
    """N spheres. Arrays are converted to contiguous float64 (``ids``: int64) on construction.

    Attributes:
        position: (N, 3) centres, m.
        radius: (N,) radii, m, all > 0.
        velocity: (N, 3) translational velocities, m/s.
        ids: (N,) int64 unique particle labels (LAMMPS atom IDs; 1..N by default).
        density: (N,) material densities, kg/m^3, or None when not known.
        time_s: simulated time of the snapshot, s, or None.
        box_lo, box_hi: (3,) simulation box corners, m, or None (both or neither).
    """

    position: np.ndarray
    radius: np.ndarray
    velocity: np.ndarray
    ids: np.ndarray
    density: np.ndarray | None = None
    time_s: float | None = None
    box_lo: np.ndarray | None = None
    box_hi: np.ndarray | None = None

    @classmethod
    def from_arrays(
        cls,
        position: np.ndarray,
        radius: np.ndarray,
        *,
        velocity: np.ndarray | None = None,
        ids: np.ndarray | None = None,
        density: np.ndarray | float | None = None,
        time_s: float | None = None,
        box_lo: np.ndarray | None = None,
        box_hi: np.ndarray | None = None,
    ) -> Packing:
        """Build a packing; missing velocities are zero, ids 1..N, a scalar density is broadcast."""
        n = np.shape(radius)[0] if np.ndim(radius) else 0
        return cls(
            position=position,
            radius=radius,
            velocity=np.zeros((n, 3)) if velocity is None else velocity,
            ids=np.arange(1, n + 1) if ids is None else ids,
            density=None if density is None else np.broadcast_to(density, (n,)),
            time_s=time_s,
            box_lo=box_lo,
            box_hi=box_hi,
        )

    def __post_init__(self) -> None:
        def put(name: str, value: object, dtype: type) -> np.ndarray:
            try:
                arr = np.ascontiguousarray(value, dtype=dtype)
            except (TypeError, ValueError) as err:
                raise PackingFileError(f"{name} is not a numeric array: {err}") from err
            object.__setattr__(self, name, arr)
            return arr

        radius = put("radius", self.radius, np.float64)
        if radius.ndim != 1:
            raise PackingFileError(f"radius must have shape (N,), got {radius.shape}")
        n = radius.shape[0]
        shapes = {"position": (n, 3), "velocity": (n, 3), "ids": (n,), "density": (n,)}
        for name, shape in shapes.items():
            if name == "density" and self.density is None:
                continue
            arr = put(name, getattr(self, name), np.int64 if name == "ids" else np.float64)
            if arr.shape != shape:
                raise PackingFileError(f"{name} must have shape {shape}, got {arr.shape}")
        problem = _first_bad_row(self.position, self.radius, self.velocity, self.density)
        if problem is not None:
            row, what = problem
            raise PackingFileError(f"row {row} (id {self.ids[row]}): {what}")
        unique, counts = np.unique(self.ids, return_counts=True)
        if np.any(counts > 1):
            raise PackingFileError(f"particle id {unique[counts > 1][0]} appears more than once")
        if self.time_s is not None:
            object.__setattr__(self, "time_s", float(self.time_s))
            if not math.isfinite(self.time_s):
                raise PackingFileError(f"time_s must be finite, got {self.time_s}")
        if (self.box_lo is None) != (self.box_hi is None):
            raise PackingFileError("give both box_lo and box_hi, or neither")
        if self.box_lo is not None:
            lo, hi = put("box_lo", self.box_lo, np.float64), put("box_hi", self.box_hi, np.float64)
            if lo.shape != (3,) or hi.shape != (3,) or not np.all(np.isfinite(lo) & (hi > lo)):
                raise PackingFileError(f"box needs finite (3,) corners with hi > lo: {lo}, {hi}")

    @property
    def n_particles(self) -> int:
        return int(self.radius.shape[0])


def _first_bad_row(
    position: np.ndarray, radius: np.ndarray, velocity: np.ndarray, density: np.ndarray | None
) -> tuple[int, str] | None:
    """(row, reason) of the first row with a non-finite value or a non-positive radius/density."""
    checks = [
        (~np.all(np.isfinite(position), axis=1), "position is NaN or infinite"),
        (~(np.isfinite(radius) & (radius > 0.0)), "radius must be positive and finite"),
        (~np.all(np.isfinite(velocity), axis=1), "velocity is NaN or infinite"),
    ]
    if density is not None:
        checks.append((~(np.isfinite(density) & (density > 0.0)), "density must be positive"))
    found = [(int(np.argmax(bad)), why) for bad, why in checks if np.any(bad)]
    return min(found) if found else None


def _build(source: str, line_of_row: np.ndarray, **fields: object) -> Packing:
    """Packing from parsed columns; validation errors name the file line of the bad row."""
    problem = _first_bad_row(
        fields["position"], fields["radius"], fields["velocity"], fields.get("density")
    )
    if problem is not None:
        row, what = problem
        raise PackingFileError(f"{source}: line {line_of_row[row]}: {what}")
    try:
        return Packing.from_arrays(**fields)
    except PackingFileError as err:
        raise PackingFileError(f"{source}: {err}") from err


# ----------------------------------------------------------------------------------------- CSV


def read_csv(path: str | Path) -> Packing:
    """Read a packing CSV (format in the module docstring); ``PackingFileError`` names the line."""
    source = str(path)
    meta: dict[str, str] = {}
    header: list[str] | None = None
    rows: list[str] = []
    numbers: list[int] = []
    with _open(path) as f:
        for number, raw in enumerate(f, start=1):
            line = raw.strip()
            if line.startswith("#"):
                key, sep, value = line[1:].partition("=")
                if sep and header is None:
                    meta[key.strip()] = value.strip()
            elif line and header is None:
                header = _csv_header(source, number, [c.strip() for c in line.split(",")])
            elif line:
                rows.append(line)
                numbers.append(number)
    if header is None:
        raise PackingFileError(f"{source}: empty file; expected a header line x,y,z,radius,...")
    col = dict(zip(header, _parse_rows(source, rows, numbers, len(header), ",").T, strict=True))
    try:
        time_s = float(meta["time_s"]) if "time_s" in meta else None
        box = [np.array(meta[k].split(), dtype=float) if k in meta else None for k in _BOX_KEYS]
    except ValueError as err:
        raise PackingFileError(f"{source}: bad metadata comment ({err})") from err
    return _build(
        source,
        np.asarray(numbers),
        position=np.column_stack([col["x"], col["y"], col["z"]]),
        radius=col["radius"],
        velocity=_velocity(col, len(rows)),
        density=col.get("density"),
        ids=_int_ids(source, col["id"], numbers) if "id" in col else None,
        time_s=time_s,
        box_lo=box[0],
        box_hi=box[1],
    )


def _parse_rows(
    source: str, rows: list[str], numbers: Sequence[int], n_cols: int, sep: str | None
) -> np.ndarray:
    """(len(rows), n_cols) float64 table of text rows; errors name the file line ``numbers[k]``."""
    split = [r.split(sep) for r in rows]
    try:
        return np.array(split, dtype=np.float64).reshape(len(rows), n_cols)
    except ValueError:
        for tokens, number in zip(split, numbers, strict=True):
            if len(tokens) != n_cols:
                raise PackingFileError(
                    f"{source}: line {number}: {len(tokens)} values, the header names {n_cols}"
                ) from None
            try:
                [float(t) for t in tokens]
            except ValueError as err:
                raise PackingFileError(f"{source}: line {number}: bad number ({err})") from None
        raise PackingFileError(f"{source}: unreadable numbers") from None


def _velocity(col: dict[str, np.ndarray], n: int) -> np.ndarray:
    if all(c in col for c in ("vx", "vy", "vz")):
        return np.column_stack([col["vx"], col["vy"], col["vz"]])
    return np.zeros((n, 3))


def _csv_header(source: str, number: int, names: list[str]) -> list[str]:
    missing = [c for c in ("x", "y", "z", "radius") if c not in names]
    if missing:
        raise PackingFileError(
            f"{source}: line {number}: the header must name columns x,y,z,radius "
            f"(optional vx,vy,vz,density,id); missing {missing} in {names}"
        )
    if len(set(names)) != len(names):
        raise PackingFileError(f"{source}: line {number}: repeated column name in {names}")
    if 0 < sum(c in names for c in ("vx", "vy", "vz")) < 3:
        raise PackingFileError(f"{source}: line {number}: give all of vx,vy,vz or none")
    return names


def _int_ids(source: str, values: np.ndarray, line_numbers: list[int] | np.ndarray) -> np.ndarray:
    ids = np.rint(values)
    bad = np.flatnonzero(~np.isfinite(values) | (ids != values))
    if bad.size:
        raise PackingFileError(f"{source}: line {line_numbers[bad[0]]}: id must be an integer")
    return ids.astype(np.int64)


def write_csv(path: str | Path, packing: Packing) -> None:
    """Write ``x,y,z,radius,vx,vy,vz[,density],id`` (SI) plus time/box metadata comments."""
    columns = [packing.position, packing.radius[:, None], packing.velocity]
    names = ["x", "y", "z", "radius", "vx", "vy", "vz"]
    if packing.density is not None:
        columns.append(packing.density[:, None])
        names.append("density")
    comments = ["# dragline packing, SI units: m, m/s, kg/m^3"]
    if packing.time_s is not None:
        comments.append(f"# time_s={_FLOAT % packing.time_s}")
    if packing.box_lo is not None and packing.box_hi is not None:
        for key, corner in zip(_BOX_KEYS, (packing.box_lo, packing.box_hi), strict=True):
            comments.append(f"# {key}=" + " ".join(_FLOAT % v for v in corner))
    fmt = ",".join([_FLOAT] * len(names) + ["%d"])
    with _writing(path) as f:
        f.write("\n".join(comments) + "\n" + ",".join([*names, "id"]) + "\n")
        f.writelines(_rows(np.hstack([*columns, packing.ids[:, None]]), fmt))


def _rows(table: np.ndarray, fmt: str) -> list[str]:
    """Lines of ``table`` (N, C) formatted with ``fmt`` (``%d`` columns must hold integers)."""
    return [fmt % tuple(row) + "\n" for row in table.tolist()]


@contextlib.contextmanager
def _writing(path: str | Path) -> Iterator[TextIO]:
    """A text file that replaces ``path`` atomically when the block ends without an error."""
    try:
        with atomic_path(path) as tmp, open(tmp, "w", encoding="utf-8") as f:
            yield f
    except OSError as err:
        raise PackingFileError(f"cannot write packing file {path}: {err.strerror}") from err


def _open(path: str | Path, mode: str = "r") -> TextIO:
    try:
        return open(path, mode, encoding="utf-8")
    except OSError as err:
        raise PackingFileError(f"cannot open packing file {path}: {err.strerror}") from err


# ------------------------------------------------------------------------------ LAMMPS dump


@dataclass
class _Snapshot:
    """Where one dump snapshot sits in the file's lines and what its header says."""

    timestep: int | None = None
    time_s: float | None = None
    n_atoms: int | None = None
    box: np.ndarray | None = None  # (3, 2) lower and upper bounds, m
    columns: tuple[str, ...] = ()
    first_atom_line: int = 0  # 0-based index into the file's lines
    truncated: str | None = None  # why the snapshot is incomplete; None when complete


def _numbers(source: str, lines: list[str], k: int, count: int, kind: type) -> list:
    """The first ``count`` values of line ``k`` (0-based) parsed as ``kind``."""
    try:
        values = [kind(t) for t in lines[k].split()[:count]]
    except ValueError as err:
        raise PackingFileError(f"{source}: line {k + 1}: {err}") from err
    if len(values) < count:
        raise PackingFileError(f"{source}: line {k + 1}: expected {count} value(s)")
    return values


def _scan_dump(source: str, lines: list[str]) -> list[_Snapshot]:
    """Index the snapshots of a ``dump custom`` text file (items UNITS, TIME, TIMESTEP,
    NUMBER OF ATOMS, BOX BOUNDS, ATOMS); incomplete ones are marked ``truncated``."""
    snapshots: list[_Snapshot] = []
    snap: _Snapshot | None = None
    pending_time: float | None = None
    i = 0
    while i < len(lines):
        line = lines[i].strip()
        if not line:
            i += 1
            continue
        if not line.startswith("ITEM:"):
            raise PackingFileError(f"{source}: line {i + 1}: expected 'ITEM:', found {line[:40]!r}")
        item = line[5:].split()
        if item[:1] == ["TIMESTEP"] and snap is not None:
            snap.truncated = f"it has no ITEM: ATOMS (a new snapshot starts at line {i + 1})"
            snapshots.append(snap)
            snap = None
        needed = 3 if item[:2] == ["BOX", "BOUNDS"] else 1
        if i + needed >= len(lines):
            snap = snap or _Snapshot(time_s=pending_time)
            snap.truncated = f"the file ends inside its header (line {i + 1}: {line!r})"
            break
        if item[:1] in (["UNITS"], ["TIME"], ["TIMESTEP"]):
            if item[0] == "TIME":
                pending_time = _numbers(source, lines, i + 1, 1, float)[0]
            elif item[0] == "TIMESTEP":
                snap = _Snapshot(_numbers(source, lines, i + 1, 1, int)[0], pending_time)
                pending_time = None
            i += 2
            continue
        if snap is None:
            raise PackingFileError(f"{source}: line {i + 1}: {line!r} before ITEM: TIMESTEP")
        if item[:3] == ["NUMBER", "OF", "ATOMS"]:
            snap.n_atoms = _numbers(source, lines, i + 1, 1, int)[0]
            i += 2
        elif item[:2] == ["BOX", "BOUNDS"]:
            if "xy" in item:
                raise PackingFileError(f"{source}: line {i + 1}: triclinic boxes are not supported")
            snap.box = np.array([_numbers(source, lines, i + d, 2, float) for d in (1, 2, 3)])
            i += 4
        elif item[:1] == ["ATOMS"]:
            if snap.n_atoms is None or snap.box is None:
                raise PackingFileError(
                    f"{source}: line {i + 1}: ITEM: ATOMS before NUMBER OF ATOMS or BOX BOUNDS"
                )
            snap.columns, snap.first_atom_line = tuple(item[1:]), i + 1
            block = lines[i + 1 : i + 1 + snap.n_atoms]
            found = next((k for k, b in enumerate(block) if b.startswith("ITEM:")), len(block))
            if found < snap.n_atoms:
                snap.truncated = f"{found} of {snap.n_atoms} atom lines after line {i + 1}"
            elif block and len(block[-1].split()) < len(snap.columns):
                snap.truncated = f"its last atom line {i + 1 + len(block)} is cut short"
            snapshots.append(snap)
            snap, i = None, i + 1 + found
        else:
            raise PackingFileError(f"{source}: line {i + 1}: unknown dump item {line!r}")
    if snap is not None:
        snap.truncated = snap.truncated or "it has no ITEM: ATOMS section"
        snapshots.append(snap)
    return snapshots


def read_lammps_dump(path: str | Path, timestep: int | None = None) -> Packing:
    """Read one snapshot of a LAMMPS/LIGGGHTS ``dump custom`` text file (SI units assumed).

    Columns may come in any order: ``id`` (else 1..N in file order), ``x y z`` (or unwrapped
    ``xu yu zu``, or box-scaled ``xs ys zs``), ``radius`` or ``diameter``, optional ``vx vy vz``
    and ``density``; others are ignored. Particles are sorted by id.

    Args:
        path: the dump file.
        timestep: the snapshot to read; None reads the last one in the file.

    Raises:
        PackingFileError: no such timestep, a truncated snapshot, a missing column or a bad line.
    """
    source = str(path)
    with _open(path) as f:
        lines = f.read().splitlines()
    snapshots = _scan_dump(source, lines)
    if not snapshots:
        raise PackingFileError(f"{source}: no snapshot found (expected 'ITEM: TIMESTEP')")
    complete = [s.timestep for s in snapshots if s.truncated is None]
    if timestep is None:
        snap = snapshots[-1]
    else:
        matches = [s for s in snapshots if s.timestep == timestep]
        if not matches:
            shown = ", ".join(str(t) for t in complete[:5]) + (" ..." if len(complete) > 5 else "")
            raise PackingFileError(f"{source}: no timestep {timestep}; the file has {shown}")
        snap = matches[-1]
    if snap.truncated is not None:
        hint = f"; pass timestep={complete[-1]} to read the last complete one" if complete else ""
        raise PackingFileError(
            f"{source}: the snapshot at timestep {snap.timestep} was truncated: "
            f"{snap.truncated}{hint}"
        )
    return _parse_snapshot(source, lines, snap)


def _parse_snapshot(source: str, lines: list[str], snap: _Snapshot) -> Packing:
    first, n, names = snap.first_atom_line, int(snap.n_atoms or 0), snap.columns
    line_of_row = np.arange(first + 1, first + n + 1)
    table = _parse_rows(source, lines[first : first + n], line_of_row, len(names), None)
    col = dict(zip(names, table.T, strict=True))
    ids = _int_ids(source, col["id"], line_of_row) if "id" in col else np.arange(1, n + 1)
    order = np.argsort(ids, kind="stable")
    box = np.zeros((3, 2)) if snap.box is None else snap.box
    lo, hi = box[:, 0], box[:, 1]
    if all(c in col for c in "xyz"):
        position = np.column_stack([col["x"], col["y"], col["z"]])
    elif all(c + "u" in col for c in "xyz"):
        position = np.column_stack([col["xu"], col["yu"], col["zu"]])
    elif all(c + "s" in col for c in "xyz"):
        position = lo + np.column_stack([col["xs"], col["ys"], col["zs"]]) * (hi - lo)
    else:
        raise PackingFileError(
            f"{source}: line {first}: the dump needs x y z (or xu yu zu, or xs ys zs) columns, "
            f"has {' '.join(names)}"
        )
    if "radius" in col:
        radius = col["radius"]
    elif "diameter" in col:
        radius = 0.5 * col["diameter"]
    else:
        raise PackingFileError(
            f"{source}: line {first}: the dump needs a radius or diameter column; add it to "
            "the dump custom command (LIGGGHTS: ... radius)"
        )
    velocity = _velocity(col, n)
    density = col.get("density")
    return _build(
        source,
        line_of_row[order],
        position=position[order],
        radius=radius[order],
        velocity=velocity[order],
        ids=ids[order],
        density=None if density is None else density[order],
        time_s=snap.time_s,
        box_lo=lo,
        box_hi=hi,
    )


def _box_of(packing: Packing) -> tuple[np.ndarray, np.ndarray]:
    """The packing's box, else the bounding box of its spheres (unit cube when empty), m."""
    if packing.box_lo is not None and packing.box_hi is not None:
        return packing.box_lo, packing.box_hi
    if packing.n_particles == 0:
        return np.zeros(3), np.ones(3)
    r = packing.radius[:, None]
    return (packing.position - r).min(axis=0), (packing.position + r).max(axis=0)


def _box_lines(lo: np.ndarray, hi: np.ndarray, suffixes: tuple[str, str, str]) -> str:
    return "".join(f"{_FLOAT % lo[k]} {_FLOAT % hi[k]}{suffixes[k]}\n" for k in range(3))


def write_lammps_dump(
    path: str | Path, packing: Packing, timestep: int = 0, append: bool = False
) -> None:
    """Write one ``dump custom`` snapshot: ``id type x y z vx vy vz radius [density]`` (SI).

    ``ITEM: TIME`` is written when ``packing.time_s`` is set; the box is the packing's box or
    the spheres' bounding box, written as fixed (``ff``). ``append`` adds a snapshot to the file.
    """
    lo, hi = _box_of(packing)
    names = ["x", "y", "z", "vx", "vy", "vz", "radius"]
    floats = [packing.position, packing.velocity, packing.radius[:, None]]
    if packing.density is not None:
        names.append("density")
        floats.append(packing.density[:, None])
    ids_types = np.column_stack([packing.ids, np.ones(packing.n_particles)])
    rows = _rows(np.hstack([ids_types, *floats]), " ".join(["%d", "%d"] + [_FLOAT] * len(names)))
    head = f"ITEM: TIME\n{_FLOAT % packing.time_s}\n" if packing.time_s is not None else ""
    head += f"ITEM: TIMESTEP\n{int(timestep)}\nITEM: NUMBER OF ATOMS\n{packing.n_particles}\n"
    head += "ITEM: BOX BOUNDS ff ff ff\n" + _box_lines(lo, hi, ("", "", ""))
    head += "ITEM: ATOMS id type " + " ".join(names) + "\n"
    snapshot = head + "".join(rows)
    if append:  # one write call: a kill leaves the earlier snapshots whole
        with _open(path, "a") as f:
            f.write(snapshot)
    else:
        with _writing(path) as f:
            f.write(snapshot)


def write_lammps_data(
    path: str | Path,
    packing: Packing,
    density: float | np.ndarray | None = None,
    box_lo: np.ndarray | None = None,
    box_hi: np.ndarray | None = None,
) -> None:
    """Write a LAMMPS data file for ``atom_style sphere`` that LIGGGHTS 3.8 ``read_data`` reads.

    Atoms lines are ``atom-ID atom-type diameter density x y z`` (type 1, SI: m, kg/m^3, m);
    a Velocities section holds ``atom-ID vx vy vz wx wy wz`` (m/s, rad/s; spin zero).

    Args:
        path: output file.
        packing: the spheres; ids must be >= 1.
        density: kg/m^3, a scalar or (N,); None uses ``packing.density``.
        box_lo, box_hi: (3,) box corners, m; None uses the packing's box or bounding box.

    Raises:
        PackingFileError: no density, ids < 1, or a centre outside ``[box_lo, box_hi)``, which
            LIGGGHTS would reject ("Did not assign all atoms correctly").
    """
    n = packing.n_particles
    rho = packing.density if density is None else np.broadcast_to(np.asarray(density, float), (n,))
    if rho is None:
        raise PackingFileError("write_lammps_data needs a density: pass density= (kg/m^3)")
    if n and not np.all(np.isfinite(rho) & (rho > 0.0)):
        raise PackingFileError("densities must be positive (LIGGGHTS rejects density <= 0)")
    if n and packing.ids.min() < 1:
        raise PackingFileError(
            f"LAMMPS atom IDs must be >= 1, smallest is {packing.ids.min()}; renumber the ids"
        )
    if box_lo is None or box_hi is None:
        lo, hi = _box_of(packing)
    else:
        lo, hi = np.asarray(box_lo, dtype=np.float64), np.asarray(box_hi, dtype=np.float64)
    outside = np.flatnonzero(np.any((packing.position < lo) | (packing.position >= hi), axis=1))
    if outside.size:
        k = outside[0]
        raise PackingFileError(
            f"particle id {packing.ids[k]} at {packing.position[k].tolist()} lies outside the "
            f"box [{lo.tolist()}, {hi.tolist()}); enlarge the box"
        )
    ids = packing.ids[:, None]
    atoms = np.column_stack([ids, np.ones(n), 2.0 * packing.radius, rho, packing.position])
    spins = np.hstack([ids, packing.velocity, np.zeros((n, 3))])
    with _writing(path) as f:
        f.write("LAMMPS data file (atom_style sphere, SI units) written by dragline_sim\n\n")
        f.write(f"{n} atoms\n1 atom types\n\n")
        f.write(_box_lines(lo, hi, (" xlo xhi", " ylo yhi", " zlo zhi")))
        # LIGGGHTS takes the whole line as the section keyword: no "# sphere" comment here.
        f.write("\nAtoms\n\n")
        f.writelines(_rows(atoms, " ".join(["%d", "%d"] + [_FLOAT] * 5)))
        f.write("\nVelocities\n\n")
        f.writelines(_rows(spins, " ".join(["%d"] + [_FLOAT] * 6)))


def read_packing(path: str | Path, timestep: int | None = None) -> Packing:
    """Read a CSV (``.csv``) or LAMMPS dump (``.dump``, ``.lammpstrj``, ``dump.*``, ``*.liggghts``
    or any file whose first line starts with ``ITEM:``); ``timestep`` applies to dumps."""
    p = Path(path)
    name = p.name.lower()
    if name.endswith(".csv"):
        return read_csv(p)
    dump_names = (".dump", ".lammpstrj", ".liggghts")
    if name.endswith(dump_names) or name.startswith("dump"):
        return read_lammps_dump(p, timestep=timestep)
    with _open(p) as f:
        first = next((line for line in f if line.strip()), "")
    if first.startswith("ITEM:"):
        return read_lammps_dump(p, timestep=timestep)
    if "," in first:
        return read_csv(p)
    raise PackingFileError(
        f"{p}: unknown packing format; use a CSV with header x,y,z,radius,... (.csv) "
        "or a LAMMPS dump custom file (.dump, .lammpstrj, dump.*)"
    )
