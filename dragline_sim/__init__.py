"""ROS-free dragline simulation: a Numba DEM engine and a dragline bucket model."""
