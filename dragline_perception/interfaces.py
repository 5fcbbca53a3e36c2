"""The package's result messages (``msg/*.msg``) for bag records, without compiled interfaces.

The pip-installed ROS 2 runtime cannot generate rclpy bindings for our own ``.msg`` files (that
needs a CMake package, see the README's "Interfaces" section). Bags of results are therefore
written and read with ``rosbags``, which builds types from the definition text at run time::

    from dragline_perception import interfaces

    typestore = interfaces.register()
    MatchedObjectArray = typestore.types["dragline_perception/msg/MatchedObjectArray"]

Definitions come from the installed package (``share/dragline_perception/msg`` found through the
ament index) when ``AMENT_PREFIX_PATH`` names an install that has it, else from the source
tree's ``msg/`` folder.
"""

from __future__ import annotations

from pathlib import Path

from rosbags.typesys import Stores, TypesysError, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

__all__ = [
    "MESSAGE_NAMES",
    "PACKAGE",
    "InterfaceError",
    "load_definitions",
    "msg_dir",
    "register",
]

PACKAGE = "dragline_perception"
MESSAGE_NAMES = ("Detection", "DetectionArray", "MatchedObject", "MatchedObjectArray")
_SOURCE_MSG_DIR = Path(__file__).resolve().parent.parent / "msg"


class InterfaceError(Exception):
    """The package's message definitions cannot be found or do not parse."""


def _installed_msg_dir() -> Path | None:
    """``share/dragline_perception/msg`` of an install on ``AMENT_PREFIX_PATH``, if any."""
    try:
        from ament_index_python.packages import get_package_share_directory
    except ImportError:
        return None
    try:
        share = Path(get_package_share_directory(PACKAGE))
    except (LookupError, OSError):  # package not indexed, or AMENT_PREFIX_PATH unset
        return None
    msg = share / "msg"
    return msg if msg.is_dir() else None


def msg_dir() -> Path:
    """The folder the definitions are read from: installed share first, then the source tree."""
    installed = _installed_msg_dir()
    if installed is not None:
        return installed
    if _SOURCE_MSG_DIR.is_dir():
        return _SOURCE_MSG_DIR
    raise InterfaceError(
        f"no message definitions: {PACKAGE} is not on AMENT_PREFIX_PATH "
        f"(source install/setup.bash after colcon build) and {_SOURCE_MSG_DIR} does not exist"
    )


def load_definitions(directory: Path | None = None) -> dict[str, str]:
    """Read every message definition.

    Args:
        directory: folder holding ``<Name>.msg`` files; defaults to :func:`msg_dir`.

    Returns:
        ``{"dragline_perception/msg/<Name>": definition text}`` for each of
        :data:`MESSAGE_NAMES`, in that order.
    """
    folder = msg_dir() if directory is None else Path(directory)
    definitions: dict[str, str] = {}
    for name in MESSAGE_NAMES:
        path = folder / f"{name}.msg"
        try:
            definitions[f"{PACKAGE}/msg/{name}"] = path.read_text(encoding="utf-8")
        except OSError as err:
            raise InterfaceError(f"cannot read message definition {path}: {err}") from err
    return definitions


def register(typestore: Typestore | None = None, directory: Path | None = None) -> Typestore:
    """Register the package's message types in a rosbags typestore.

    Args:
        typestore: the store to extend; a fresh ``Stores.ROS2_JAZZY`` store when omitted.
        directory: where to read the ``.msg`` files; see :func:`load_definitions`.

    Returns:
        The same typestore, now also holding ``dragline_perception/msg/<Name>`` for each name.
    """
    store = get_typestore(Stores.ROS2_JAZZY) if typestore is None else typestore
    types = {}
    for typename, text in load_definitions(directory).items():
        try:
            types.update(get_types_from_msg(text, typename))
        except TypesysError as err:
            raise InterfaceError(f"{typename} does not parse: {err}") from err
    store.register(types)
    return store
