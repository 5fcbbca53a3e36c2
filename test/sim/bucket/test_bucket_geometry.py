"""Bucket geometry against independent references.

- Volumes: a box-shaped design's capacity is w h l by hand; an inclined design's is the integral
  of its cross-section areas, written out by hand below; a thick box shell's steel volume is the
  sum of its plates.
- Table 3.5 of the thesis for the Esco Mark IV (dimensions and rated capacity).
- Winding, watertightness and STL round trips: trimesh's own checks and the engine's
  TriangleMesh validation; bad files are real files written to tmp_path.
- Zone densities: spheres cut in halves and quarters by zone faces, counted by hand.
- Frames: RigidMotion's own world_vertices.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
import trimesh

from dragline_sim.bucket.geometry import (
    BucketDesign,
    Zone,
    bucket_surface,
    bucket_triangle_mesh,
    density_zones,
    esco_mark_iv,
    from_bucket_frame,
    load_bucket_mesh,
    measuring_region,
    measuring_region_from_mesh,
    struck_capacity_m3,
    to_bucket_frame,
    write_bucket_stl,
    zone_densities,
)
from dragline_sim.dem.boundaries import RigidMotion, TriangleMesh
from dragline_sim.errors import ConfigError, MeshError

BOX = BucketDesign(width_m=4.0, height_m=2.0, length_m=6.0)  # vertical walls, flat lip
INCLINED = BucketDesign(
    width_m=3.0, height_m=2.0, length_m=4.0, side_inclination_deg=10.0,
    rear_inclination_deg=20.0, lip_angle_deg=25.0, lip_length_m=0.5,
)  # fmt: skip


def _hand_capacity(d: BucketDesign) -> float:
    """Integral of cross sections: body above the floor plus the wedge over the sloping lip."""
    ts = math.tan(math.radians(d.side_inclination_deg))
    tr = math.tan(math.radians(d.rear_inclination_deg))
    a = math.radians(d.lip_angle_deg)
    h, w_top, length = d.height_m, d.width_m, d.length_m
    w_floor, l_floor = w_top - 2 * h * ts, length - h * tr  # floor level, x = 0 to rear wall
    # body: width(z) = w_floor + 2 ts z, length(z) = l_floor + tr z, z in 0..h
    body = w_floor * l_floor * h + (w_floor * tr + 2 * ts * l_floor) * h**2 / 2
    body += 2 * ts * tr * h**3 / 3
    # wedge: depth D rises linearly 0..drop over the lip's run; area(D) = w_floor D - ts D^2
    drop, run = d.lip_length_m * math.sin(a), d.lip_length_m * math.cos(a)
    wedge = run * (w_floor * drop / 2 - ts * drop**2 / 3)
    return body + wedge


def test_box_capacity_is_width_height_length():
    assert struck_capacity_m3(BOX) == pytest.approx(4.0 * 2.0 * 6.0, rel=1e-12)


def test_inclined_capacity_matches_the_cross_section_integral():
    assert struck_capacity_m3(INCLINED) == pytest.approx(_hand_capacity(INCLINED), rel=1e-12)


def test_esco_mark_iv_reproduces_table_3_5():
    d = esco_mark_iv()
    assert (d.width_m, d.height_m, d.length_m, d.rated_capacity_m3) == (4.0, 2.7, 5.2, 42.8)
    assert struck_capacity_m3(d) == pytest.approx(42.8, rel=5e-3)
    assert _hand_capacity(d) == pytest.approx(42.8, rel=5e-3)
    assert 0.0 < d.side_inclination_deg < 30.0
    assert not d.arch  # the thesis omits the arch and rigging


def test_esco_mark_iv_at_the_field_trial_capacity_keeps_table_3_5_dimensions():
    """3.3.7 gives the field trial's Mark IV 47 m^3: same outer size, steeper sides, and the
    hand-integrated cross-section (independent of the solver) holds 47 m^3."""
    rated, field = esco_mark_iv(), esco_mark_iv(47.0)
    assert (field.width_m, field.height_m, field.length_m) == (4.0, 2.7, 5.2)
    assert field.rated_capacity_m3 == 47.0
    assert _hand_capacity(field) == pytest.approx(47.0, rel=5e-3)
    assert 0.0 <= field.side_inclination_deg < rated.side_inclination_deg


def test_an_unreachable_capacity_is_refused_with_the_reachable_range():
    with pytest.raises(ConfigError, match="holds .* m\\^3"):
        esco_mark_iv(80.0)


@pytest.mark.parametrize("design", [BOX, INCLINED, esco_mark_iv()], ids=["box", "inclined", "esco"])
def test_surface_is_consistent_and_normals_point_into_the_bucket(design):
    surface = bucket_surface(replace(design, teeth=0))
    assert surface.is_winding_consistent
    assert len(surface.faces) == 12
    assert np.all(surface.area_faces > 1e-6)
    assert len(np.unique(np.sort(surface.faces, axis=1), axis=0)) == len(surface.faces)
    TriangleMesh(surface.vertices, surface.faces)  # the engine's validation
    struck = measuring_region(design, extension=0.0)
    centres = surface.triangles_center
    assert np.all(struck.contains(centres + 1e-3 * surface.face_normals))
    assert not np.any(struck.contains(centres - 1e-3 * surface.face_normals))


def test_thick_box_shell_is_closed_with_the_plates_steel_volume():
    t = 0.05
    shell = bucket_surface(replace(BOX, plate_thickness_m=t))
    assert shell.is_watertight and shell.is_winding_consistent and shell.volume > 0
    w, h, length = BOX.width_m, BOX.height_m, BOX.length_m
    outer = (w + 2 * t) * (length + t) * (h + t)  # grown down, sideways and back; open top/front
    assert shell.volume == pytest.approx(outer - w * length * h, rel=1e-9)
    TriangleMesh(shell.vertices, shell.faces)


def test_teeth_arch_and_thickness_still_validate():
    design = replace(esco_mark_iv(), arch=True, plate_thickness_m=0.04)
    surface = bucket_surface(design)
    assert surface.is_winding_consistent
    assert len(surface.split(only_watertight=True)) == 1 + design.teeth + 1  # shell, teeth, arch
    mesh = bucket_triangle_mesh(design, name="esco")
    assert mesh.name == "esco" and len(mesh.faces) == len(surface.faces)
    tips = surface.vertices[:, 0].max()
    assert tips == pytest.approx(0.45 * math.cos(math.radians(20.0)))  # teeth ahead of the lip


def test_stl_round_trip(tmp_path):
    design = esco_mark_iv()
    path = write_bucket_stl(design, tmp_path / "esco.stl")
    loaded = load_bucket_mesh(path)
    original = bucket_surface(design).vertices
    assert loaded.name == "esco" and len(loaded.faces) == len(bucket_surface(design).faces)
    assert len(loaded.vertices) == len(original)
    gap = np.linalg.norm(original[:, None, :] - loaded.vertices[None, :, :], axis=2)
    assert gap.min(axis=1).max() < 1e-6 and gap.min(axis=0).max() < 1e-6


def _write(tmp_path, name, vertices, faces):
    path = tmp_path / name
    trimesh.Trimesh(vertices, faces, process=False).export(path)
    return path


def test_load_rejects_degenerate_face(tmp_path):
    s = bucket_surface(BOX)
    line = np.array([[-1.0, 0.0, 1.0], [-2.0, 0.0, 1.0], [-3.0, 0.0, 1.0]])  # collinear
    faces = np.vstack([s.faces, len(s.vertices) + np.arange(3)])
    path = _write(tmp_path, "degenerate.obj", np.vstack([s.vertices, line]), faces)
    with pytest.raises(MeshError, match="degenerate"):
        load_bucket_mesh(path)


def test_load_rejects_a_flipped_face(tmp_path):
    s = bucket_surface(BOX)
    faces = s.faces.copy()
    faces[3] = faces[3, ::-1]
    with pytest.raises(MeshError, match="winding is inconsistent"):
        load_bucket_mesh(_write(tmp_path, "flipped.obj", s.vertices, faces))


def test_load_rejects_millimetres_and_inches_and_accepts_the_right_scale(tmp_path):
    s = bucket_surface(esco_mark_iv())
    mm = _write(tmp_path, "esco_mm.stl", s.vertices * 1000.0, s.faces)
    with pytest.raises(MeshError, match=r"wrong unit.*scale=0\.001 for millimetres"):
        load_bucket_mesh(mm)  # 5.6 km, beyond the engine's 200 m limit too
    inches = _write(tmp_path, "esco_in.stl", s.vertices / 0.0254, s.faces)
    with pytest.raises(MeshError, match=r"0\.0254 for inches"):
        load_bucket_mesh(inches)  # 221 m
    decimetres = _write(tmp_path, "esco_dm.stl", s.vertices * 10.0, s.faces)
    with pytest.raises(MeshError, match=r"spans 5\d\.?\d* m with scale=1, outside 0\.3\.\.30 m"):
        load_bucket_mesh(decimetres)  # 56 m: within the engine's limit, not a bucket's
    tiny = _write(tmp_path, "esco_km.stl", s.vertices / 1000.0, s.faces)
    with pytest.raises(MeshError, match="wrong unit"):
        load_bucket_mesh(tiny)
    mesh = load_bucket_mesh(mm, scale=0.001, name="bucket")
    assert mesh.name == "bucket"
    assert np.ptp(mesh.vertices, axis=0).max() == pytest.approx(np.ptp(s.vertices, 0).max())


def test_load_missing_file_and_bad_scale(tmp_path):
    with pytest.raises(MeshError, match="does not exist"):
        load_bucket_mesh(tmp_path / "nothing.stl")
    with pytest.raises(ConfigError, match="scale"):
        load_bucket_mesh(tmp_path / "nothing.stl", scale=-1.0)


@pytest.mark.parametrize(
    "changes, match",
    [
        ({"width_m": -1.0}, r"width_m = -1.0 is out of range; use 0 < width_m <= 30"),
        ({"height_m": 4000.0}, r"height_m = 4000.0 is out of range"),
        ({"side_inclination_deg": 50.0}, r"side_inclination_deg .* < 45"),
        ({"side_inclination_deg": 40.0, "height_m": 3.0}, r"no floor .*_deg < 33.69"),
        ({"rear_inclination_deg": 59.0, "length_m": 3.0}, r"59.0 and lip_length_m = 0.5 leave no"),
        ({"lip_angle_deg": 75.0}, r"lip_angle_deg .* <= 60"),
        ({"lip_length_m": 0.0}, r"0 < lip_length_m"),
        ({"teeth": 2.5}, r"teeth = 2.5 must be an integer"),
        ({"teeth": 3}, r"needs tooth_length_m > 0"),
        ({"arch": "yes"}, r"arch = 'yes' must be True or False"),
        ({"plate_thickness_m": 0.3}, r"plate_thickness_m = 0.3 is out of range"),
        ({"rated_capacity_m3": 0.0}, r"rated_capacity_m3"),
        ({"width_m": float("nan")}, r"width_m = nan"),
    ],
)
def test_bad_designs_say_what_to_change(changes, match):
    fields = {"width_m": 4.0, "height_m": 2.0, "length_m": 6.0} | changes
    with pytest.raises(ConfigError, match=match):
        BucketDesign(**fields)


def test_motion_with_a_centre_is_refused():
    with pytest.raises(ConfigError, match="center = 0"):
        bucket_triangle_mesh(BOX, motion=RigidMotion(center=np.array([1.0, 0.0, 0.0])))


def test_box_measuring_region_volume_and_membership():
    region = measuring_region(BOX)
    w, h, length = BOX.width_m, BOX.height_m, BOX.length_m
    assert region.volume_m3 == pytest.approx(w * length * h * 1.5, rel=1e-12)
    inside = [[-length / 2, 0.0, 0.75 * h], [-0.01, 1.99, 1.49 * h]]
    outside = [[-length - 0.01, 0, 1.0], [-1.0, 0.0, 1.5 * h + 0.01], [0.01, 0, 1], [-1, 0, -0.01]]
    assert region.contains(inside).all()
    assert not region.contains(outside).any()
    from_mesh = measuring_region_from_mesh(bucket_surface(BOX).vertices, 0.5, h)
    assert from_mesh.volume_m3 == pytest.approx(region.volume_m3, rel=1e-12)
    assert measuring_region(BOX, extension=0.0).volume_m3 == pytest.approx(w * length * h)


def test_sloping_lip_region_covers_the_lip_wedge_but_not_under_the_floor():
    d = esco_mark_iv()
    region = measuring_region(d)
    assert region.volume_m3 == pytest.approx(42.8 + d.width_m * d.length_m * 0.5 * d.height_m)
    behind_rear = [d.rear_floor_x_m - 0.3 * d.height_m, 0.0, 0.3 * d.height_m]
    lip_wedge, under_floor = [-0.05, 0.0, -0.01], [d.lip_root_x_m - 0.5, 0.0, -0.01]
    above = [-2.0, 0.0, 1.5 * d.height_m + 0.01]
    assert region.contains([lip_wedge, [-2.0, 0.0, 1.4 * d.height_m]]).all()
    assert not region.contains([behind_rear, under_floor, above]).any()
    assert region.contains(np.zeros((0, 3))).shape == (0,)
    with pytest.raises(ConfigError, match="extension = -0.5 must be in 0..5"):
        measuring_region(d, extension=-0.5)
    with pytest.raises(ConfigError, match=r"shape \(V >= 4, 3\)"):
        measuring_region_from_mesh(np.zeros((3, 3)))
    with pytest.raises(ConfigError, match=r"\(N, 3\)"):
        region.contains([1.0, 2.0, 3.0])


def test_density_zones_follow_figure_5_17():
    zones = density_zones(BOX)
    assert [z.name for z in zones] == ["I", "II", "III", "IV", "V", "VI", "VII", "VIII", "IX"]
    centres = np.array([(z.lo + z.hi) / 2 for z in zones])
    assert np.allclose(centres[:3, 0], [5.0, 3.0, 1.0])
    assert np.allclose(centres[3:6, 0], [-1.0, -3.0, -5.0]) and np.allclose(centres[3:6, 2], 0.5)
    assert np.allclose(centres[6:, 0], [-1.0, -3.0, -5.0]) and np.allclose(centres[6:, 2], 1.5)
    assert [z.volume_m3 for z in zones] == pytest.approx([4.0] * 3 + [8.0] * 6)
    struck = measuring_region(esco_mark_iv(), extension=0.0)
    for zone in density_zones(esco_mark_iv())[3:]:
        corners = np.array(
            [[(zone.lo, zone.hi)[k >> i & 1][i] for i in range(3)] for k in range(8)]
        )
        assert struck.contains(corners).all(), zone.name
    with pytest.raises(ConfigError, match="lo < hi"):
        Zone("bad", (0, 0, 0), (1, -1, 1))


def test_zone_densities_against_a_hand_count():
    # BOX zones: I x 4.5..5.5, y -2..2, z -0.5..0.5; inside x thirds -2..0, -4..-2, -6..-4,
    # z halves 0..1, 1..2. Spheres cut by one face count half, by an edge a quarter.
    position = [
        (5.0, 0.0, 0.0),  # 10 kg wholly in I
        (5.0, 2.0, 0.0),  # 4 kg half in I, half outside every zone
        (-2.0, 0.0, 0.5),  # 8 kg halves to IV and V
        (-4.0, 1.0, 1.0),  # 12 kg quarters to V, VI, VIII, IX
        (-5.0, 0.0, 1.0),  # 2 kg halves to VI and IX
        (10.0, 0.0, 0.0),  # 7 kg nowhere
    ]
    radius = [0.2, 0.3, 0.3, 0.25, 0.1, 0.5]
    mass = [10.0, 4.0, 8.0, 12.0, 2.0, 7.0]
    expected_mass = [12.0, 0, 0, 4.0, 4.0 + 3.0, 3.0 + 1.0, 0, 3.0, 3.0 + 1.0]
    volume = [4.0] * 3 + [8.0] * 6
    got = zone_densities(density_zones(BOX), position, radius, mass)
    assert got.shape == (9,)
    assert got == pytest.approx(np.array(expected_mass) / volume, abs=1e-9)
    assert np.all(zone_densities(density_zones(BOX), np.zeros((0, 3)), [], []) == 0)
    with pytest.raises(ConfigError, match="mass must have shape"):
        zone_densities(density_zones(BOX), position, radius, mass[:2])


def test_bucket_frame_inverts_rigid_motion():
    motion = RigidMotion(linear_velocity=(1.5, 0.0, -0.2), angular_velocity=(0.05, 0.3, 0.1))
    mesh = bucket_triangle_mesh(esco_mark_iv(), motion=motion)
    rotation, translation, _, _ = motion.state(2.0)
    world = mesh.world_vertices(2.0)
    assert np.allclose(to_bucket_frame(world, rotation, translation), mesh.vertices, atol=1e-12)
    assert np.allclose(from_bucket_frame(mesh.vertices, rotation, translation), world, atol=1e-12)
    with pytest.raises(ConfigError, match="rotation matrix"):
        to_bucket_frame(world, 2 * rotation, translation)
