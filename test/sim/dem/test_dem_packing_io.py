"""Packing files: round trips in tmp_path, hand-written LAMMPS dumps, and broken files."""

from pathlib import Path

import numpy as np
import pytest

from dragline_sim.dem.packing_io import (
    Packing,
    read_csv,
    read_lammps_dump,
    read_packing,
    write_csv,
    write_lammps_data,
    write_lammps_dump,
)
from dragline_sim.errors import PackingFileError


def _packing(n: int = 7, seed: int = 0, **kwargs: object) -> Packing:
    rng = np.random.default_rng(seed)
    return Packing.from_arrays(
        rng.uniform(0.1, 0.9, (n, 3)),
        rng.uniform(0.01, 0.02, n),
        velocity=rng.normal(size=(n, 3)),
        **kwargs,
    )


def _assert_same(a: Packing, b: Packing) -> None:
    for name in ("position", "radius", "velocity", "ids"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    for name in ("density", "box_lo", "box_hi"):
        x, y = getattr(a, name), getattr(b, name)
        assert (x is None) == (y is None), name
        if x is not None:
            np.testing.assert_array_equal(x, y, err_msg=name)
    assert a.time_s == b.time_s


# --------------------------------------------------------------------------- Packing


def test_from_arrays_defaults() -> None:
    p = Packing.from_arrays(np.zeros((2, 3)), [0.1, 0.2], density=2650.0)
    np.testing.assert_array_equal(p.ids, [1, 2])
    np.testing.assert_array_equal(p.velocity, np.zeros((2, 3)))
    np.testing.assert_array_equal(p.density, [2650.0, 2650.0])
    assert p.position.dtype == np.float64 and p.ids.dtype == np.int64 and p.n_particles == 2


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"position": np.zeros((3, 2))}, r"position must have shape \(3, 3\)"),
        ({"radius": [0.1, -0.1, 0.1]}, r"row 1 \(id 2\): radius must be positive"),
        ({"position": [[0, 0, 0], [0, np.nan, 0], [0, 0, 0]]}, r"row 1 \(id 2\): position"),
        ({"velocity": [[0, 0, 0], [0, 0, 0], [np.inf, 0, 0]]}, r"row 2 \(id 3\): velocity"),
        ({"ids": [4, 5, 4]}, "id 4 appears more than once"),
        ({"box_lo": np.zeros(3)}, "both box_lo and box_hi"),
        ({"density": [1.0, 0.0, 1.0]}, r"row 1 \(id 2\): density"),
    ],
)
def test_packing_validation_names_the_row(kwargs: dict, match: str) -> None:
    fields = {"position": np.zeros((3, 3)), "radius": [0.1, 0.1, 0.1]} | kwargs
    with pytest.raises(PackingFileError, match=match):
        Packing.from_arrays(**fields)


# ------------------------------------------------------------------------------- CSV


def test_csv_round_trip_is_exact(tmp_path: Path) -> None:
    p = _packing(
        density=2500.0,
        time_s=0.125,
        box_lo=np.zeros(3),
        box_hi=np.ones(3),
        ids=np.array([9, 3, 5, 1, 2, 7, 8]),
    )
    write_csv(tmp_path / "p.csv", p)
    _assert_same(read_csv(tmp_path / "p.csv"), p)
    assert (tmp_path / "p.csv").read_text().splitlines()[4] == "x,y,z,radius,vx,vy,vz,density,id"


def test_csv_minimal_columns_in_any_order(tmp_path: Path) -> None:
    path = tmp_path / "min.csv"
    path.write_text("# measured bed\nradius, z,y,x,colour\n0.01,3,2,1,red\n\n0.02,6,5,4,blue\n")
    with pytest.raises(PackingFileError, match="line 3: bad number"):
        read_csv(path)
    path.write_text("radius, z,y,x,colour\n0.01,3,2,1,0\n\n0.02,6,5,4,1\n")
    p = read_csv(path)
    np.testing.assert_array_equal(p.position, [[1, 2, 3], [4, 5, 6]])
    np.testing.assert_array_equal(p.radius, [0.01, 0.02])
    np.testing.assert_array_equal(p.velocity, np.zeros((2, 3)))
    np.testing.assert_array_equal(p.ids, [1, 2])
    assert p.density is None and p.time_s is None and p.box_lo is None


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("x,y,z,radius\n0,0,0,0.1\n0,0,abc,0.1\n", r"line 3: bad number"),
        ("x,y,z,radius\n0,0,0,0.1\n0,0,0\n", r"line 3: 3 values, the header names 4"),
        ("x,y,z\n0,0,0\n", r"line 1: the header must name columns x,y,z,radius.*'radius'"),
        ("0,0,0,0.1\n", r"line 1: the header must name"),
        ("x,y,z,radius,vx\n0,0,0,0.1,1\n", "vx,vy,vz or none"),
        ("x,y,z,radius\n0,0,0,0.1\n\n1,1,1,-0.1\n", "line 4: radius must be positive"),
        ("x,y,z,radius,id\n0,0,0,0.1,1.5\n", "line 2: id must be an integer"),
        ("# only a comment\n", "empty file"),
        ("# time_s=soon\nx,y,z,radius\n", "bad metadata"),
    ],
)
def test_corrupt_csv_names_the_line(tmp_path: Path, text: str, match: str) -> None:
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(PackingFileError, match=match):
        read_csv(path)


def test_missing_file_is_a_packing_error(tmp_path: Path) -> None:
    with pytest.raises(PackingFileError, match="cannot open"):
        read_csv(tmp_path / "nope.csv")


# ------------------------------------------------------------------------ LAMMPS dump

# Two snapshots as LIGGGHTS writes them with `dump custom ... radius id xs vy type zs vx ys vz`:
# columns shuffled, scaled coordinates, ids out of order.
DUMP = """ITEM: TIMESTEP
1000
ITEM: NUMBER OF ATOMS
2
ITEM: BOX BOUNDS ff ff ff
0.0 2.0
-1.0 1.0
0.0 4.0
ITEM: ATOMS radius id xs vy type zs vx ys vz
0.01 2 0.5 0.0 1 0.25 0.0 0.5 0.0
0.02 1 0.25 0.0 1 0.5 0.0 0.75 0.0
ITEM: TIMESTEP
2000
ITEM: NUMBER OF ATOMS
3
ITEM: BOX BOUNDS ff ff pp
0.0 2.0
-1.0 1.0
0.0 4.0
ITEM: ATOMS radius id xs vy type zs vx ys vz
0.03 7 0.0 2.0 1 1.0 1.0 0.0 3.0
0.01 2 0.5 0.5 1 0.25 0.0 0.5 0.0
0.02 1 0.25 0.0 2 0.5 -1.0 0.75 0.0
"""


def test_dump_with_shuffled_columns_and_scaled_coordinates(tmp_path: Path) -> None:
    path = tmp_path / "dump.liggghts"
    path.write_text(DUMP)
    p = read_lammps_dump(path)  # the last snapshot
    np.testing.assert_array_equal(p.ids, [1, 2, 7])
    # x = xlo + xs (xhi - xlo), etc., worked by hand
    np.testing.assert_allclose(p.position, [[0.5, 0.5, 2.0], [1.0, 0.0, 1.0], [0.0, -1.0, 4.0]])
    np.testing.assert_array_equal(p.radius, [0.02, 0.01, 0.03])
    np.testing.assert_array_equal(p.velocity, [[-1.0, 0.0, 0.0], [0.0, 0.5, 0.0], [1.0, 2.0, 3.0]])
    np.testing.assert_array_equal(p.box_lo, [0.0, -1.0, 0.0])
    np.testing.assert_array_equal(p.box_hi, [2.0, 1.0, 4.0])
    assert p.density is None and p.time_s is None

    first = read_lammps_dump(path, timestep=1000)
    np.testing.assert_array_equal(first.ids, [1, 2])
    np.testing.assert_allclose(first.position[0], [0.5, 0.5, 2.0])
    with pytest.raises(PackingFileError, match="no timestep 5; the file has 1000, 2000"):
        read_lammps_dump(path, timestep=5)


def test_dump_with_unscaled_coordinates_diameter_density_and_time(tmp_path: Path) -> None:
    text = (
        "ITEM: UNITS\nsi\nITEM: TIME\n0.5\nITEM: TIMESTEP\n10\nITEM: NUMBER OF ATOMS\n1\n"
        "ITEM: BOX BOUNDS pp pp pp\n0 1\n0 1\n0 1\n"
        "ITEM: ATOMS id type diameter x y z density\n4 1 0.02 0.1 0.2 0.3 2650\n"
    )
    (tmp_path / "a.dump").write_text(text)
    p = read_lammps_dump(tmp_path / "a.dump")
    assert p.time_s == 0.5 and p.ids.tolist() == [4]
    np.testing.assert_array_equal(p.radius, [0.01])
    np.testing.assert_array_equal(p.density, [2650.0])
    np.testing.assert_array_equal(p.position, [[0.1, 0.2, 0.3]])


def test_truncated_dump_says_so(tmp_path: Path) -> None:
    path = tmp_path / "cut.dump"
    path.write_text(DUMP[: DUMP.rindex("0.02 1")])  # crash while writing the last snapshot
    with pytest.raises(PackingFileError, match="timestep 2000 was truncated.*timestep=1000"):
        read_lammps_dump(path)
    assert read_lammps_dump(path, timestep=1000).n_particles == 2
    path.write_text(DUMP[:-10])  # last line cut in the middle
    with pytest.raises(PackingFileError, match="truncated: its last atom line 23 is cut short"):
        read_lammps_dump(path)
    path.write_text(DUMP[: DUMP.index("ITEM: BOX BOUNDS ff ff pp") + 30])  # inside the header
    with pytest.raises(PackingFileError, match="timestep 2000 was truncated"):
        read_lammps_dump(path)


@pytest.mark.parametrize(
    ("text", "match"),
    [
        (
            DUMP.replace("ITEM: BOX BOUNDS ff ff ff", "ITEM: BOX BOUNDS xy xz yz pp pp pp"),
            "triclinic",
        ),
        (DUMP.replace("radius id", "r id"), "radius or diameter"),
        (DUMP.replace("xs vy", "q vy"), "x y z"),
        (DUMP.replace("0.03 7", "0.03 x7"), "line 21: bad number"),
        ("hello\n", "line 1: expected 'ITEM:'"),
    ],
)
def test_bad_dump_names_the_problem(tmp_path: Path, text: str, match: str) -> None:
    (tmp_path / "bad.dump").write_text(text)
    with pytest.raises(PackingFileError, match=match):
        read_lammps_dump(tmp_path / "bad.dump")


def test_dump_round_trip_and_append(tmp_path: Path) -> None:
    a = _packing(
        density=np.linspace(2000, 3000, 7), time_s=1.5, box_lo=np.zeros(3), box_hi=np.ones(3)
    )
    b = _packing(seed=1)
    path = tmp_path / "run.lammpstrj"
    write_lammps_dump(path, a, timestep=100)
    write_lammps_dump(path, b, timestep=200, append=True)
    _assert_same(read_lammps_dump(path, timestep=100), a)
    back = read_lammps_dump(path)
    for name in ("position", "radius", "velocity", "ids"):
        np.testing.assert_array_equal(getattr(back, name), getattr(b, name))
    # b had no box: the bounding box of its spheres was written
    np.testing.assert_allclose(back.box_lo, (b.position - b.radius[:, None]).min(axis=0))


# ------------------------------------------------------------------------ LAMMPS data


def _read_data_like_liggghts(path: Path) -> dict:
    """Parse a data file the way LIGGGHTS 3.8 read_data does (read_data.cpp): skip line 1,
    header lines matched by keyword, then section keyword lines taken whole, one line skipped
    after each keyword, then exactly N lines."""
    lines = path.read_text().splitlines()
    header: dict = {}
    i = 1
    while i < len(lines):
        line = lines[i].split("#")[0]
        i += 1
        if not line.strip():
            continue
        for key in ("atoms", "atom types", "xlo xhi", "ylo yhi", "zlo zhi"):
            if key in line:
                header[key] = [float(v) for v in line.split()[: 1 if "atom" in key else 2]]
                break
        else:
            i -= 1
            break
    n = int(header["atoms"][0])
    sections = {}
    while i < len(lines):
        if not lines[i].strip():
            i += 1
            continue
        keyword = lines[i].strip()
        assert keyword in ("Atoms", "Velocities"), f"LIGGGHTS: Unknown identifier {keyword!r}"
        rows = [row.split() for row in lines[i + 2 : i + 2 + n]]
        assert all(len(r) == 7 for r in rows)  # no image flags in either section
        assert all(len(row) < 256 for row in lines[i + 2 : i + 2 + n])  # MAXLINE
        sections[keyword] = np.array(rows, dtype=float)
        i += 2 + n
    return header | sections


def test_data_file_for_atom_style_sphere(tmp_path: Path) -> None:
    p = _packing(ids=np.arange(10, 17))
    path = tmp_path / "bed.data"
    write_lammps_data(path, p, density=2650.0, box_lo=np.zeros(3), box_hi=np.ones(3))
    data = _read_data_like_liggghts(path)
    assert data["atoms"] == [7.0] and data["atom types"] == [1.0]
    assert data["xlo xhi"] == [0.0, 1.0] and data["zlo zhi"] == [0.0, 1.0]
    atoms = data["Atoms"]  # atom-ID atom-type diameter density x y z
    np.testing.assert_array_equal(atoms[:, 0], p.ids)
    np.testing.assert_array_equal(atoms[:, 1], 1)
    np.testing.assert_array_equal(0.5 * atoms[:, 2], p.radius)
    np.testing.assert_array_equal(atoms[:, 3], 2650.0)
    np.testing.assert_array_equal(atoms[:, 4:7], p.position)
    vel = data["Velocities"]  # atom-ID vx vy vz wx wy wz
    np.testing.assert_array_equal(vel[:, 0], p.ids)
    np.testing.assert_array_equal(vel[:, 1:4], p.velocity)
    np.testing.assert_array_equal(vel[:, 4:], 0.0)


def test_data_file_rejects_what_liggghts_would(tmp_path: Path) -> None:
    p = _packing()
    with pytest.raises(PackingFileError, match="needs a density"):
        write_lammps_data(tmp_path / "a.data", p)
    with pytest.raises(PackingFileError, match="outside the box"):
        write_lammps_data(tmp_path / "a.data", p, 2650.0, np.zeros(3), np.full(3, 0.5))
    zero_ids = Packing.from_arrays(p.position, p.radius, ids=np.arange(7))
    with pytest.raises(PackingFileError, match="IDs must be >= 1"):
        write_lammps_data(tmp_path / "a.data", zero_ids, 2650.0)


# ------------------------------------------------------------------------- dispatch


def test_read_packing_dispatches(tmp_path: Path) -> None:
    p = _packing()
    write_csv(tmp_path / "a.csv", p)
    write_lammps_dump(tmp_path / "dump.5000", p)
    write_lammps_dump(tmp_path / "snapshot.txt", p)
    write_csv(tmp_path / "table.txt", p)
    for name in ("a.csv", "dump.5000", "snapshot.txt", "table.txt"):
        np.testing.assert_array_equal(read_packing(tmp_path / name).position, p.position)
    (tmp_path / "x.bin").write_text("garbage\n")
    with pytest.raises(PackingFileError, match="unknown packing format"):
        read_packing(tmp_path / "x.bin")
