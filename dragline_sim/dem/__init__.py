"""Discrete element method (DEM) engine for granular material."""
