"""Peer DEM codes run side by side with ``dragline_sim`` to validate it.

``liggghts`` writes LIGGGHTS 3.8 input decks and data files from our arrays, runs the
``liggghts`` executable (serial or under ``mpirun``) and parses its dumps and force logs back
into numpy arrays. Nothing here imports the engine; both codes meet only through plain arrays.
"""
