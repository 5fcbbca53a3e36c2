"""``dragline sim-demo`` (the second half of ``dragline demo``): the DEM demo.

For now: a small DEM bed deposited under gravity and a flat blade dragged through it at
0.5 m/s, printing the settled bed's figures and the blade's drag force against distance (it
rises as the blade compacts the material against the box's far wall). It grows with the
project (the detector node on the sample bag, a bucket-fill payload curve).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from dragline_sim.dem.analysis import coordination_number, packing_fraction
from dragline_sim.dem.boundaries import RigidMotion, TriangleMesh, box_walls
from dragline_sim.dem.contact import LinearContactModel
from dragline_sim.dem.engine import Simulation
from dragline_sim.dem.packing import SettleCriteria, deposit_by_gravity

BED = dict(count=2000, radius_m=0.004, density_kg_per_m3=2500.0, box_m=(0.12, 0.06, 0.2))
MODEL = LinearContactModel(
    normal_stiffness=4e4,
    shear_stiffness=4e4 * 2 / 7,
    friction=0.5,
    normal_damping_ratio=0.3,
    shear_damping_ratio=0.3,
)


def blade_mesh(width_y: float, height_z: float, x: float, z0: float) -> TriangleMesh:
    """A flat vertical blade (two triangles) in the plane x = const."""
    v = np.array(
        [
            [x, -0.01, z0],
            [x, width_y + 0.01, z0],
            [x, width_y + 0.01, z0 + height_z],
            [x, -0.01, z0 + height_z],
        ]
    )
    return TriangleMesh(v, np.array([[0, 1, 2], [0, 2, 3]]), name="blade")


def main(argv: list[str] | None = None) -> int:
    """The DEM demo: a bed deposited under gravity and a blade dragged through it."""
    parser = argparse.ArgumentParser(
        prog="dragline sim-demo", description=__doc__.split("\n\n")[0]
    )
    parser.add_argument("--particles", type=int, default=BED["count"])
    parser.add_argument("--drag-steps", type=int, default=12000)
    parser.add_argument("--threads", type=int, default=None)
    args = parser.parse_args(argv)
    started = time.perf_counter()
    r = BED["radius_m"]
    lx, ly, lz = BED["box_m"]
    print(
        f"[demo] depositing {args.particles} spheres (r = {r * 1e3:.0f} mm) in a "
        f"{lx:.2f} x {ly:.2f} m box ...",
        flush=True,
    )
    bed = deposit_by_gravity(
        np.full(args.particles, r),
        (0, 0, 0),
        (lx, ly, lz),
        BED["density_kg_per_m3"],
        MODEL,
        threads=args.threads,
        criteria=SettleCriteria(max_speed_m_per_s=0.05),
        progress=True,
    )
    top = float(np.quantile(bed.position[:, 2] + bed.radius, 0.98))
    core_lo, core_hi = (2 * r * 3, 2 * r * 3, 2 * r * 3), (lx - 6 * r, ly - 6 * r, top - 6 * r)
    phi = packing_fraction(bed.position, bed.radius, core_lo, core_hi)
    z = coordination_number(bed.position, bed.radius)
    print(
        f"[demo] settled after {bed.step_count} steps: bed height {top * 1e3:.1f} mm, "
        f"packing fraction {phi:.3f}, coordination number {z:.2f}"
    )
    speed = 0.5
    depth = 0.5 * top
    blade = blade_mesh(ly, 0.1, x=0.0, z0=top - depth)  # starts on the x = 0 wall
    blade.motion = RigidMotion(linear_velocity=(speed, 0.0, 0.0))
    sim = Simulation(
        bed.position,
        bed.radius,
        BED["density_kg_per_m3"],
        ball_model=MODEL,
        planes=box_walls((0, 0, 0), (lx, ly, lz)),
        meshes=[blade],
        dt=bed.dt,
        threads=args.threads,
    )
    print(f"[demo] dragging a blade {depth * 1e3:.0f} mm deep at {speed} m/s:")
    print("   distance_mm  drag_force_N (resisting the blade's motion)")
    chunk = max(1, args.drag_steps // 8)
    for _ in range(8):
        sim.step(chunk)
        force, _moment = sim.boundary_forces()["blade"]
        print(f"   {speed * sim.time * 1e3:11.1f}  {-force[0]:12.3f}")
    print(f"[demo] done in {time.perf_counter() - started:.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
