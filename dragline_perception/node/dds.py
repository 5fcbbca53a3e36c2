"""The DDS settings the node needs for raw camera images: a Fast DDS profile with large
shared-memory segments (``fastdds_large_images.xml`` beside this module; why: its comment).

:func:`use_large_image_profile` points Fast DDS at that profile through the environment, before
``rclpy.init`` creates the participant, unless the user has chosen a profile of their own or
another middleware. Camera drivers that publish raw images on the same host need the same
profile (export the variable for them too), or a compressed image transport.
"""

from __future__ import annotations

import os
from collections.abc import MutableMapping
from pathlib import Path

PROFILE = Path(__file__).with_name("fastdds_large_images.xml")
PROFILE_VARIABLES = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")


def use_large_image_profile(environ: MutableMapping[str, str] | None = None) -> Path | None:
    """Set the Fast DDS profile variables to :data:`PROFILE` in ``environ`` (default: this
    process's environment, inherited by its children); returns the profile now in force, or
    None when the middleware is not Fast DDS. A profile the user set already is kept."""
    environ = os.environ if environ is None else environ
    rmw = environ.get("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    if not rmw.startswith("rmw_fastrtps"):
        return None
    chosen = next((environ[v] for v in PROFILE_VARIABLES if environ.get(v)), None)
    if chosen:
        return Path(chosen)
    for variable in PROFILE_VARIABLES:
        environ[variable] = str(PROFILE)
    return PROFILE
