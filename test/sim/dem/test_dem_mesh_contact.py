"""Ball-mesh contacts against the equivalent plane, a closest-point construction by hand, and
momentum balance; STL loading and mesh validation.

References, independent of the engine's facet kernel:
- the static force of a linear contact is k_n (R - d) along (centre - closest point), with the
  closest point worked out by hand (face interior, edge, vertex, box clamping);
- a Plane through the closest point (the engine's simpler plane path) must give the same force;
- Newton's third law and the impulse-momentum theorem for the mesh resultant.

Forces are read right after construction: the constructor computes them, and with zero
velocity the dashpots and shear springs contribute nothing.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import trimesh

from dragline_sim.dem.boundaries import Plane, RigidMotion, TriangleMesh
from dragline_sim.dem.contact import LinearContactModel
from dragline_sim.dem.engine import Simulation
from dragline_sim.errors import MeshError

RADIUS = 0.01  # m
DENSITY = 2500.0  # kg/m^3
KN = 1.0e4  # N/m
MODEL = LinearContactModel(normal_stiffness=KN, friction=0.5)
SIDE = 0.05  # m, side of the square meshes (5 radii)


pytestmark = pytest.mark.usefixtures("one_numba_thread")


def _square(z: float = 0.0) -> TriangleMesh:
    """The square [0, SIDE]^2 at height z, two triangles sharing the diagonal (0,0)-(SIDE,SIDE)."""
    vertices = np.array([[0, 0, z], [SIDE, 0, z], [SIDE, SIDE, z], [0, SIDE, z]], dtype=float)
    return TriangleMesh(vertices, np.array([[0, 1, 2], [0, 2, 3]]), name="square")


def _static_force(centre, **boundaries) -> tuple[np.ndarray, Simulation]:
    sim = Simulation(
        np.asarray(centre, dtype=float).reshape(1, 3),
        RADIUS,
        DENSITY,
        ball_model=MODEL,
        gravity=(0.0, 0.0, 0.0),
        dt=1e-5,
        **boundaries,
    )
    return sim.force[0].copy(), sim


def _expected_force(centre, closest) -> np.ndarray:
    """k_n (R - d) n, n the unit vector from the closest point to the centre."""
    offset = np.asarray(centre, dtype=float) - np.asarray(closest, dtype=float)
    distance = float(np.linalg.norm(offset))
    return KN * (RADIUS - distance) * offset / distance


# centre, closest point on the square (worked out by hand), feature
SQUARE_CASES = {
    "face": ((0.035, 0.012, 0.7 * RADIUS), (0.035, 0.012, 0.0)),
    "shared_diagonal_edge": ((0.02, 0.02, 0.6 * RADIUS), (0.02, 0.02, 0.0)),
    "shared_diagonal_edge_off_grid": ((0.0213, 0.0213, 0.55 * RADIUS), (0.0213, 0.0213, 0.0)),
    "outer_edge": ((0.025, -0.004, 0.005), (0.025, 0.0, 0.0)),
    "outer_vertex": ((SIDE + 0.003, -0.003, 0.006), (SIDE, 0.0, 0.0)),
    "shared_vertex": ((-0.003, -0.004, 0.005), (0.0, 0.0, 0.0)),
}


@pytest.mark.parametrize("case", list(SQUARE_CASES))
def test_mesh_force_equals_plane_force_for_face_edge_and_vertex(case: str) -> None:
    """One contact, k_n (R - d) along the closest-point direction, for every feature; a sphere
    on the diagonal shared by two coplanar triangles must not be counted twice."""
    centre, closest = SQUARE_CASES[case]
    mesh_force, sim = _static_force(centre, meshes=[_square()])
    offset = np.subtract(centre, closest)
    plane = Plane(point=closest, normal=offset, name="equivalent")
    plane_force, _ = _static_force(centre, planes=[plane])
    expected = _expected_force(centre, closest)
    np.testing.assert_allclose(plane_force, expected, rtol=1e-9, atol=1e-12 * KN * RADIUS)
    np.testing.assert_allclose(mesh_force, expected, rtol=1e-9, atol=1e-12 * KN * RADIUS)
    assert np.count_nonzero(sim.slot_body[0] >= 0) == 1


def _fan(n_triangles: int) -> TriangleMesh:
    """A flat fan of triangles around the origin in z = 0 (radius 5 R), as STL exports have."""
    angle = np.linspace(0.0, 2.0 * math.pi, n_triangles, endpoint=False)
    rim = np.c_[SIDE * np.cos(angle), SIDE * np.sin(angle), np.zeros(n_triangles)]
    vertices = np.vstack([[0.0, 0.0, 0.0], rim])
    faces = np.array([[0, 1 + k, 1 + (k + 1) % n_triangles] for k in range(n_triangles)])
    return TriangleMesh(vertices, faces, name="fan")


@pytest.mark.parametrize("n_triangles", [6, 8, 12])
def test_flat_fan_of_triangles_gives_one_plane_contact(n_triangles: int) -> None:
    """A flat surface is a plane however it is triangulated: a sphere over a fan of thin
    triangles near their common vertex must feel exactly k_n (R - h) upwards.

    Positions off every edge (angles not multiples of the fan angle), so only triangulation, not
    rounding, is exercised.
    """
    mesh = _fan(n_triangles)
    height = 0.5 * RADIUS
    worst = 0.0
    for angle in np.radians([7.0, 23.0, 41.0, 100.0, 200.0]):
        for rho in (0.2 * RADIUS, 0.5 * RADIUS, 0.8 * RADIUS):
            centre = (rho * math.cos(angle), rho * math.sin(angle), height)
            force, _ = _static_force(centre, meshes=[mesh])
            expected = np.array([0.0, 0.0, KN * (RADIUS - height)])
            worst = max(worst, float(np.linalg.norm(force - expected) / expected[2]))
    assert worst < 1e-9, f"force off by {worst:.1%} of the plane force"


@pytest.mark.parametrize("angle_deg", [90.0, 180.0, 270.0])
def test_sphere_on_a_shared_edge_of_a_split_square_gets_one_contact(angle_deg: float) -> None:
    """A square split by both diagonals (four triangles round the centre); centres right above
    the interior edges, where the closest point of both neighbours is (up to rounding) the same
    point on their shared edge: one contact, not two."""
    mesh = _fan(4)
    height = 0.5 * RADIUS
    angle = math.radians(angle_deg)
    for rho in (0.2 * RADIUS, 0.5 * RADIUS, 0.8 * RADIUS):
        centre = (rho * math.cos(angle), rho * math.sin(angle), height)
        force, _ = _static_force(centre, meshes=[mesh])
        np.testing.assert_allclose(
            force,
            [0.0, 0.0, KN * (RADIUS - height)],
            rtol=1e-9,
            atol=1e-9 * KN * RADIUS,
            err_msg=f"centre {centre}",
        )


def test_box_edge_and_corner_give_the_closest_point_force() -> None:
    """Convex features of a closed box (trimesh): one contact at the edge or corner, the force
    along (centre - clamp(centre, box)) as for a sphere against a solid box."""
    half = 0.05
    box = trimesh.creation.box(extents=(2 * half, 2 * half, 2 * half))
    mesh = TriangleMesh(box.vertices, box.faces, name="box")
    for centre in [
        (half + 0.004, half + 0.005, 0.013),  # near the edge x = y = half
        (half + 0.004, -half - 0.004, half + 0.005),  # near a corner
        (0.012, -0.021, half + 0.006),  # above the top face
    ]:
        closest = np.clip(centre, -half, half)
        force, sim = _static_force(centre, meshes=[mesh])
        np.testing.assert_allclose(
            force, _expected_force(centre, closest), rtol=1e-9, atol=1e-12 * KN * RADIUS
        )
        assert np.count_nonzero(sim.slot_body[0] >= 0) == 1


def test_concave_corner_gives_the_sum_of_two_face_forces() -> None:
    """Floor z = 0 and wall x = 0 (two triangles each) meeting at 90 deg: two face contacts."""
    floor = np.array([[0, 0, 0], [SIDE, 0, 0], [SIDE, SIDE, 0], [0, SIDE, 0]], dtype=float)
    wall = np.array([[0, 0, 0], [0, SIDE, 0], [0, SIDE, SIDE], [0, 0, SIDE]], dtype=float)
    faces = np.array([[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7]])
    corner = TriangleMesh(np.vstack([floor, wall]), faces, name="corner")
    d_wall, d_floor = 0.002, 0.003
    centre = (RADIUS - d_wall, 0.0213, RADIUS - d_floor)
    force, sim = _static_force(centre, meshes=[corner])
    np.testing.assert_allclose(
        force, [KN * d_wall, 0.0, KN * d_floor], rtol=1e-9, atol=1e-12 * KN * RADIUS
    )
    assert np.count_nonzero(sim.slot_body[0] >= 0) == 2


def test_mesh_resultant_obeys_newtons_third_law_with_moment_about_the_motion_centre() -> None:
    """boundary_forces() of a mesh is minus the particles' contact forces, and its moment about
    the mesh's motion centre is sum (r - c) x F over the contacts (lines of action through the
    sphere centres at zero velocity)."""
    centre_of_motion = np.array([0.1, 0.2, -0.05])
    box = trimesh.creation.box(extents=(0.1, 0.1, 0.1))
    mesh = TriangleMesh(
        box.vertices, box.faces, name="box", motion=RigidMotion(center=centre_of_motion)
    )
    centres = np.array([[0.053, 0.012, -0.01], [0.01, -0.02, 0.057], [-0.054, 0.054, 0.02]])
    sim = Simulation(
        centres, RADIUS, DENSITY, ball_model=MODEL, meshes=[mesh], gravity=(0.0, 0.0, 0.0), dt=1e-5
    )
    force, moment = sim.boundary_forces()["box"]
    assert np.all(np.linalg.norm(sim.force, axis=1) > 0.0)
    np.testing.assert_allclose(force, -sim.force.sum(axis=0), rtol=1e-12, atol=1e-15)
    expected_moment = np.cross(centres - centre_of_motion, -sim.force).sum(axis=0)
    np.testing.assert_allclose(moment, expected_moment, rtol=1e-9, atol=1e-12)


def test_plane_resultant_obeys_newtons_third_law() -> None:
    plane = Plane(point=(0.0, 0.0, 0.0), normal=(0.0, 0.0, 1.0), name="floor")
    centres = np.array([[0.0, 0.0, 0.008], [0.05, 0.01, 0.009]])
    sim = Simulation(
        centres, RADIUS, DENSITY, ball_model=MODEL, planes=[plane], gravity=(0.0, 0.0, 0.0), dt=1e-5
    )
    force, moment = sim.boundary_forces()["floor"]
    np.testing.assert_allclose(force, [0.0, 0.0, -KN * (0.002 + 0.001)], rtol=1e-12)
    np.testing.assert_allclose(moment, np.cross(centres, -sim.force).sum(axis=0), rtol=1e-9)


def _tilted_grid(cells: int, side: float, theta: float) -> TriangleMesh:
    """A flat floor of cells x cells squares (each split by one diagonal) through the origin,
    tilted by theta about y: its normal is (sin theta, 0, cos theta)."""
    n = cells + 1
    flat = np.array(
        [[(i - cells / 2) * side, (j - cells / 2) * side, 0.0] for j in range(n) for i in range(n)]
    )
    c, s = math.cos(theta), math.sin(theta)
    tilt = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
    faces = []
    for j in range(cells):
        for i in range(cells):
            a = j * n + i
            faces += [[a, a + 1, a + n + 1], [a, a + n + 1, a + n]]
    return TriangleMesh(flat @ tilt.T, np.array(faces), name="slope")


def test_sphere_rolling_down_a_triangulated_slope_moves_as_on_a_plane() -> None:
    """Reference: the same sphere on the equivalent Plane. Rolling down a slope needs a loaded
    shear spring (2/7 m g sin theta); crossing faces, edges and diagonals changes the contact's
    feature key, and the spring's history must follow it or the sphere slips at each crossing."""
    g = 9.81
    theta = math.radians(15.0)
    normal = np.array([math.sin(theta), 0.0, math.cos(theta)])
    mass = 4.0 / 3.0 * math.pi * RADIUS**3 * DENSITY
    model = LinearContactModel(
        normal_stiffness=KN, friction=0.3, normal_damping_ratio=0.3, shear_damping_ratio=0.3
    )
    start = ((RADIUS - mass * g * math.cos(theta) / KN) * normal + [0.001, 0.0013, 0.0])[None]
    velocity = np.array([[0.0, 0.3, 0.0]])  # across the slope, over the cell diagonals
    spin = np.cross(normal, velocity[0])[None] / RADIUS  # rolling: v + w x (-R n) = 0
    dt = 0.1 * math.sqrt(mass / KN)
    runs = {}
    for name, boundary in [
        ("mesh", dict(meshes=[_tilted_grid(12, 0.25 * SIDE, theta)])),
        ("plane", dict(planes=[Plane(point=(0, 0, 0), normal=normal, name="slope")])),
    ]:
        sim = Simulation(
            start,
            RADIUS,
            DENSITY,
            ball_model=model,
            velocity=velocity,
            spin=spin,
            dt=dt,
            gravity=(0.0, 0.0, -g),
            **boundary,
        )
        sim.step(int(0.15 / dt))
        runs[name] = np.concatenate([sim.position[0], sim.velocity[0], sim.spin[0]])
    travelled = np.linalg.norm(runs["plane"][:3] - start[0])
    assert travelled > 0.04  # several cells of 1.25 cm
    np.testing.assert_allclose(runs["mesh"], runs["plane"], rtol=1e-9, atol=1e-12)


# --- 8: a moving mesh pushes a sphere ------------------------------------------------------------
def test_moving_mesh_pushes_a_sphere_across_a_frictionless_floor() -> None:
    """A vertical plate at constant speed V hits a resting sphere on a frictionless floor.

    References: the plate is a wall of infinite mass, so the sphere leaves at V (1 + e) with e
    of the damped oscillator (m_c = m); the impulse the plate receives is -m dv (momentum).
    """
    speed = 0.5
    beta = 0.3
    model = LinearContactModel(
        normal_stiffness=KN, friction=0.0, normal_damping_ratio=beta, normal_damping_rate=0.0
    )
    g = 9.81
    mass = 4.0 / 3.0 * math.pi * RADIUS**3 * DENSITY
    plate = TriangleMesh(
        np.array([[0, -SIDE, 0], [0, SIDE, 0], [0, SIDE, SIDE], [0, -SIDE, SIDE]], dtype=float),
        np.array([[0, 1, 2], [0, 2, 3]]),
        name="plate",
        motion=RigidMotion(linear_velocity=(speed, 0.0, 0.0)),
    )
    floor = Plane(point=(0.0, 0.0, 0.0), normal=(0.0, 0.0, 1.0), name="floor")
    start = np.array([[0.03, 0.0, RADIUS - mass * g / KN]])
    dt = 0.02 * math.sqrt(mass / KN)
    sim = Simulation(
        start,
        RADIUS,
        DENSITY,
        ball_model=model,
        meshes=[plate],
        planes=[floor],
        gravity=(0.0, 0.0, -g),
        dt=dt,
    )
    impulse = np.zeros(3)
    pushed = 0
    peak = 0.0
    for _ in range(int(0.08 / dt)):
        sim.step()
        plate_force = sim.boundary_forces()["plate"][0]
        if np.any(plate_force != 0.0):
            pushed += 1
        peak = min(peak, plate_force[0])  # the sphere pushes back on the plate: F_x < 0
        impulse += plate_force * dt
    restitution = math.exp(-math.pi * beta / math.sqrt(1.0 - beta * beta))
    assert pushed > 50, "the plate should have been in contact for many steps"
    assert peak < -0.5 * mass * speed * math.sqrt(KN / mass)  # ~ k_n x_max, x_max ~ V / omega
    assert sim.velocity[0, 0] >= speed
    assert sim.velocity[0, 0] == pytest.approx(speed * (1.0 + restitution), rel=0.01)
    assert impulse[0] == pytest.approx(-mass * sim.velocity[0, 0], rel=1e-3)
    assert abs(sim.velocity[0, 1]) < 1e-9 * speed


# --- 9: loading meshes ------------------------------------------------------------------------
def test_box_stl_loads_with_shared_vertices(tmp_path) -> None:
    path = tmp_path / "bucket_box.stl"
    trimesh.creation.box(extents=(0.1, 0.2, 0.3)).export(path)
    mesh = TriangleMesh.load(path)
    assert mesh.name == "bucket_box"
    assert mesh.faces.shape == (12, 3)
    assert mesh.vertices.shape == (8, 3)  # STL triangle soup merged into a closed box
    assert mesh.edges.shape == (18, 2)
    np.testing.assert_allclose(np.ptp(mesh.vertices, axis=0), [0.1, 0.2, 0.3], rtol=1e-6)
    scaled = TriangleMesh.load(path, scale=10.0)
    np.testing.assert_allclose(np.ptp(scaled.vertices, axis=0), [1.0, 2.0, 3.0], rtol=1e-6)


def _write_stl(path, vertices, faces) -> None:
    trimesh.Trimesh(np.asarray(vertices, float), np.asarray(faces), process=False).export(path)


def test_stl_with_a_degenerate_face_is_rejected(tmp_path) -> None:
    path = tmp_path / "degenerate.stl"
    vertices = 0.1 * np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [2, 0, 0]])
    _write_stl(path, vertices, [[0, 1, 2], [0, 1, 3]])
    with pytest.raises(MeshError, match="degenerate"):
        TriangleMesh.load(path)


@pytest.mark.parametrize("suffix", ["stl", "obj"])
def test_mesh_file_with_nan_vertices_is_rejected(tmp_path, suffix: str) -> None:
    """A NaN vertex must be reported, not silently dropped with its faces (holes in the wall)."""
    box = trimesh.creation.box(extents=(0.1, 0.1, 0.1))
    vertices = box.vertices.copy()
    vertices[0] = np.nan
    path = tmp_path / f"nan.{suffix}"
    _write_stl(path, vertices, box.faces)
    with pytest.raises(MeshError, match="NaN"):
        TriangleMesh.load(path)


@pytest.mark.parametrize("suffix", ["stl", "obj"])
def test_mesh_file_with_inconsistent_winding_is_rejected(tmp_path, suffix: str) -> None:
    box = trimesh.creation.box(extents=(0.1, 0.1, 0.1))
    faces = box.faces.copy()
    faces[0] = faces[0][::-1]
    path = tmp_path / f"flipped.{suffix}"
    _write_stl(path, box.vertices, faces)
    with pytest.raises(MeshError, match="winding"):
        TriangleMesh.load(path)


@pytest.mark.parametrize("extent_mm", [4000.0, 20000.0])
def test_mesh_in_millimetres_without_scale_is_rejected(tmp_path, extent_mm: float) -> None:
    """A dragline bucket (about 4 m) exported in millimetres, and a 20 m boom; loading them
    without scale=0.001 must say so rather than build a 4 km bucket."""
    path = tmp_path / "bucket_mm.stl"
    trimesh.creation.box(extents=(extent_mm, 0.6 * extent_mm, 0.5 * extent_mm)).export(path)
    with pytest.raises(MeshError, match="scale"):
        TriangleMesh.load(path)
    mesh = TriangleMesh.load(path, scale=0.001)
    assert np.ptp(mesh.vertices, axis=0).max() == pytest.approx(extent_mm / 1000.0, rel=1e-6)


def test_missing_and_unreadable_mesh_files_raise_mesh_error(tmp_path) -> None:
    with pytest.raises(MeshError, match="does not exist"):
        TriangleMesh.load(tmp_path / "absent.stl")
    garbage = tmp_path / "garbage.stl"
    garbage.write_bytes(b"\x00\x01 not an stl at all")
    with pytest.raises(MeshError):
        TriangleMesh.load(garbage)
