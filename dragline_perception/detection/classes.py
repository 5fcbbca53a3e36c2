"""The DragNet label map: 18 classes (thesis 4.3.1, Figure 4.16).

Eight pieces of mobile equipment (the dragline bucket counted among them), nine terrain
formations (Fmn_A to Fmn_H and Fmn_J; there is no Fmn_I) and site personnel. Class ids are
0-based indices into :data:`CLASS_NAMES`; the detector's background is not a class id (SSD's
sigmoid scores carry no background column).
"""

from __future__ import annotations

__all__ = [
    "CLASS_NAMES",
    "EQUIPMENT",
    "FORMATIONS",
    "NUM_CLASSES",
    "PERSONNEL",
    "class_id",
]

CLASS_NAMES: tuple[str, ...] = (
    "Blast Drill",
    "Dozer",
    "Dragline",
    "Dragline Bucket",
    "Fmn_A",
    "Fmn_B",
    "Fmn_C",
    "Fmn_D",
    "Fmn_E",
    "Fmn_F",
    "Fmn_G",
    "Fmn_H",
    "Fmn_J",
    "Grader",
    "Haul Truck",
    "Human",
    "Loader",
    "Shovel",
)
NUM_CLASSES = len(CLASS_NAMES)

FORMATIONS: tuple[str, ...] = tuple(name for name in CLASS_NAMES if name.startswith("Fmn_"))
PERSONNEL: tuple[str, ...] = ("Human",)
EQUIPMENT: tuple[str, ...] = tuple(
    name for name in CLASS_NAMES if name not in FORMATIONS and name not in PERSONNEL
)

_ID_BY_NAME = {name: index for index, name in enumerate(CLASS_NAMES)}


def class_id(name: str) -> int:
    """0-based id of a class name; raises ``KeyError`` naming the known classes."""
    try:
        return _ID_BY_NAME[name]
    except KeyError:
        raise KeyError(f"unknown class {name!r}; the label map has {list(CLASS_NAMES)}") from None
