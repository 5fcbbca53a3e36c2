"""The dragline bucket-fill model on the DEM engine (thesis 3.3, 3.4.3-3.4.4, 5.3-5.4).

Layers, in one direction: ``geometry`` (the bucket and its measuring regions) and ``formation``
(the bed) -> ``drag`` (kinematics) -> ``measure`` (payload, forces, zones; ``formulas`` holds the
thesis's equations 3.32-3.37) -> ``run`` (one run folder) -> ``experiments`` (scenarios, sweeps,
comparison, validation against the Newlands field payloads).
"""
