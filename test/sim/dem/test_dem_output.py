"""VTK/PVD/CSV outputs read back with an independent reader written from the file format specs.

The VTK XML reader below follows the format description (VTK User's Guide, "VTK XML file
formats") and VTK's vtkXMLDataParser::ReadUncompressedData: an inline binary DataArray is one
base64 stream holding a header_type byte count followed by the raw values in byte_order.
"""

import base64
import csv
import struct
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from dragline_sim.dem.output import TimeSeriesCsv, write_mesh_vtk, write_particles_vtk, write_pvd
from dragline_sim.errors import ConfigError, MeshError

_STRUCT = {
    "Float32": "f",
    "Float64": "d",
    "Int8": "b",
    "Int16": "h",
    "Int32": "i",
    "Int64": "q",
    "UInt8": "B",
    "UInt16": "H",
    "UInt32": "I",
    "UInt64": "Q",
}


def _decode(element: ET.Element, root: ET.Element) -> np.ndarray:
    """Values of one DataArray as float64/int64, shaped (n, components) or (n,)."""
    kind = _STRUCT[element.get("type")]
    components = int(element.get("NumberOfComponents", "1"))
    if element.get("format") == "ascii":
        values = [float(t) if kind in "fd" else int(t) for t in element.text.split()]
    else:
        assert element.get("format") == "binary"
        endian = "<" if root.get("byte_order") == "LittleEndian" else ">"
        header = "Q" if root.get("header_type") == "UInt64" else "I"
        raw = base64.b64decode("".join(element.text.split()))
        (nbytes,) = struct.unpack(endian + header, raw[: struct.calcsize(header)])
        body = raw[struct.calcsize(header) :]
        assert nbytes == len(body)
        values = list(struct.unpack(f"{endian}{nbytes // struct.calcsize(kind)}{kind}", body))
    arr = np.array(values)
    return arr.reshape(-1, components) if components > 1 else arr


def _read_vtp(path: Path) -> dict:
    root = ET.parse(path).getroot()
    assert root.get("type") == "PolyData" and root.get("version") == "1.0"
    piece = root.find("PolyData/Piece")
    out = {"piece": piece.attrib, "points": _decode(piece.find("Points/DataArray"), root)}
    for group in ("PointData", "CellData", "Verts", "Polys"):
        node = piece.find(group)
        if node is not None:
            out[group] = {a.get("Name"): _decode(a, root) for a in node.findall("DataArray")}
            out[group + "@"] = node.attrib
    return out


@pytest.mark.parametrize("encoding", ["binary", "ascii"])
def test_particles_read_back(tmp_path: Path, encoding: str) -> None:
    rng = np.random.default_rng(0)
    n = 50
    position = rng.normal(size=(n, 3))
    radius = rng.uniform(0.01, 0.02, n)
    velocity = rng.normal(size=(n, 3))
    ids = np.arange(100, 100 + n)
    contact = rng.random(n) > 0.5
    stress = rng.random(n).astype(np.float32)
    path = tmp_path / "frame_0001.vtp"
    write_particles_vtk(
        path,
        position,
        radius,
        {"velocity": velocity, "id": ids, "in_contact": contact, "s": stress},
        encoding=encoding,
    )
    vtp = _read_vtp(path)
    assert vtp["piece"]["NumberOfPoints"] == str(n) and vtp["piece"]["NumberOfVerts"] == str(n)
    np.testing.assert_array_equal(vtp["points"], position)
    data = vtp["PointData"]
    assert vtp["PointData@"]["Scalars"] == "radius"
    np.testing.assert_array_equal(data["radius"], radius)
    np.testing.assert_array_equal(data["velocity"], velocity)
    np.testing.assert_array_equal(data["id"], ids)
    np.testing.assert_array_equal(data["in_contact"], contact.astype(int))
    np.testing.assert_array_equal(data["s"], stress)
    np.testing.assert_array_equal(vtp["Verts"]["connectivity"], np.arange(n))
    np.testing.assert_array_equal(vtp["Verts"]["offsets"], np.arange(1, n + 1))


def test_particle_types_in_the_file(tmp_path: Path) -> None:
    path = tmp_path / "f.vtp"
    write_particles_vtk(path, np.zeros((2, 3)), np.ones(2), {"flag": np.array([True, False])})
    arrays = {a.get("Name"): a.get("type") for a in ET.parse(path).iter("DataArray")}
    assert arrays == {
        None: "Float64",
        "radius": "Float64",
        "flag": "UInt8",
        "connectivity": "Int64",
        "offsets": "Int64",
    }


def test_empty_particle_set(tmp_path: Path) -> None:
    write_particles_vtk(tmp_path / "e.vtp", np.zeros((0, 3)), np.zeros(0))
    vtp = _read_vtp(tmp_path / "e.vtp")
    assert vtp["points"].size == 0 and vtp["piece"]["NumberOfPoints"] == "0"


@pytest.mark.parametrize(
    ("args", "match"),
    [
        ((np.zeros((3, 2)), np.ones(3), None), "position"),
        ((np.zeros((3, 3)), np.ones(2), None), "radius"),
        ((np.zeros((3, 3)), np.ones(3), {"v": np.ones((4, 3))}), "'v' must have shape"),
        ((np.zeros((3, 3)), np.ones(3), {"": np.ones(3)}), "non-empty"),
        ((np.zeros((3, 3)), np.ones(3), {"c": np.ones(3, dtype=complex)}), "complex"),
        ((np.zeros((3, 3)), np.ones(3), {"h": np.ones(3, dtype=np.float16)}), "float16"),
        ((np.zeros((3, 3)), np.ones(3), {"radius": np.ones(3)}), "radius argument"),
    ],
)
def test_particle_arguments_are_checked(tmp_path: Path, args: tuple, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        write_particles_vtk(tmp_path / "x.vtp", *args)


def test_suffix_must_be_vtp(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=".vtp"):
        write_particles_vtk(tmp_path / "x.vtk", np.zeros((1, 3)), np.ones(1))


@pytest.mark.parametrize("encoding", ["binary", "ascii"])
def test_mesh_read_back(tmp_path: Path, encoding: str) -> None:
    vertices = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], dtype=float)
    faces = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]], dtype=np.int32)
    pressure = np.array([1.0, 2.0, 3.0, 4.5])
    normals = np.eye(4, 3)
    write_mesh_vtk(
        tmp_path / "bucket.vtp",
        vertices,
        faces,
        {"pressure_pa": pressure, "normal": normals},
        encoding=encoding,
    )
    vtp = _read_vtp(tmp_path / "bucket.vtp")
    assert vtp["piece"]["NumberOfPolys"] == "4" and vtp["piece"]["NumberOfVerts"] == "0"
    np.testing.assert_array_equal(vtp["points"], vertices)
    offsets = vtp["Polys"]["offsets"]
    connectivity = vtp["Polys"]["connectivity"]
    starts = np.concatenate(([0], offsets[:-1]))
    read_faces = [connectivity[s:e].tolist() for s, e in zip(starts, offsets, strict=True)]
    assert read_faces == faces.tolist()
    np.testing.assert_array_equal(vtp["CellData"]["pressure_pa"], pressure)
    np.testing.assert_array_equal(vtp["CellData"]["normal"], normals)


@pytest.mark.parametrize(
    ("faces", "match"),
    [
        (np.array([[0, 1, 4]]), r"face 0 = \[0, 1, 4\] refers to a vertex outside 0..3"),
        (np.array([[0, -1, 2]]), "outside"),
        (np.array([[0, 1]]), "shape"),
        (np.array([[0.0, 1.0, 2.0]]), "integer"),
    ],
)
def test_broken_mesh_raises(tmp_path: Path, faces: np.ndarray, match: str) -> None:
    with pytest.raises(MeshError, match=match):
        write_mesh_vtk(tmp_path / "m.vtp", np.zeros((4, 3)), faces)


def test_pvd_lists_frames(tmp_path: Path) -> None:
    entries = [(0.0, "particles_0000.vtp"), (0.005, "particles_0001.vtp")]
    write_pvd(tmp_path / "run.pvd", entries)
    root = ET.parse(tmp_path / "run.pvd").getroot()
    assert root.get("type") == "Collection"
    sets = root.findall("Collection/DataSet")
    assert [(float(d.get("timestep")), d.get("file")) for d in sets] == entries
    with pytest.raises(ConfigError, match="finite time"):
        write_pvd(tmp_path / "run.pvd", [(float("nan"), "a.vtp")])
    assert not list(tmp_path.glob(".*tmp*"))  # no temporary files left behind


# -------------------------------------------------------------------------- time series


def test_time_series_csv_writes_and_resumes(tmp_path: Path) -> None:
    path = tmp_path / "bucket.csv"
    columns = ("time_s", "fill_mass_kg", "step")
    with TimeSeriesCsv(path, columns) as ts:
        ts.append({"time_s": 0.0, "fill_mass_kg": 0.1, "step": 0})
        ts.append({"time_s": 0.5, "fill_mass_kg": np.float32(2.5), "step": np.int64(100)})
        assert len(path.read_text().splitlines()) == 3  # flushed without closing
    with TimeSeriesCsv(path, columns) as ts:
        ts.append({"time_s": np.array(1.0), "fill_mass_kg": float("nan"), "step": True})
    with path.open(newline="") as f:
        rows = list(csv.reader(f))
    assert rows[0] == list(columns)
    assert rows[1:] == [["0.0", "0.1", "0"], ["0.5", "2.5", "100"], ["1.0", "nan", "1"]]


def test_time_series_drops_a_partial_last_row(tmp_path: Path) -> None:
    path = tmp_path / "ts.csv"
    path.write_text("t,x\n0.0,1.0\n0.5,2")  # killed mid-row
    with TimeSeriesCsv(path, ["t", "x"]) as ts:
        ts.append({"t": 0.5, "x": 2.5})
    assert path.read_text() == "t,x\n0.0,1.0\n0.5,2.5\n"
    path.write_text("t,x")  # killed right after the header
    with TimeSeriesCsv(path, ["t", "x"]) as ts:
        ts.append({"t": 0.0, "x": 1.0})
    assert path.read_text() == "t,x\n0.0,1.0\n"


def test_time_series_header_mismatch_and_bad_rows(tmp_path: Path) -> None:
    path = tmp_path / "ts.csv"
    with TimeSeriesCsv(path, ["t", "x"]) as ts:
        with pytest.raises(ConfigError, match=r"missing \['x'\].*unknown \['y'\]"):
            ts.append({"t": 0.0, "y": 1.0})
        with pytest.raises(ConfigError, match="needs a number"):
            ts.append({"t": 0.0, "x": "one"})
    with pytest.raises(ConfigError, match=r"already exists with columns \[t,x\].*\[t,y\]"):
        TimeSeriesCsv(path, ["t", "y"])
    with pytest.raises(ConfigError, match="unique"):
        TimeSeriesCsv(tmp_path / "b.csv", ["t", "t"])
    with pytest.raises(ConfigError, match="commas"):
        TimeSeriesCsv(tmp_path / "b.csv", ["a,b"])
