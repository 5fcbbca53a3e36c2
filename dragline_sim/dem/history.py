"""Contact history: what each piece of the law keeps from one step to the next, by name.

A history table is a float64 array with one row per contact and one column per slot; the slots
are declared here, once, each by the piece that owns it, and compiled code reads them through
the offsets generated below (``H_*`` for the contact history, ``R_*`` for the rolling history,
which exists only beside laws with rolling resistance). :meth:`HistoryLayout.named` views a
table as a structured array with the same names, for host code and tests; checkpoints store
the slot names, so a file whose layout differs can be read by name (:meth:`HistoryLayout.adopt`).

Adding a piece with history: add its slots to the layout it belongs to, at the end (older
checkpoints then load with those slots at their fill value).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Slot:
    """One named history slot: ``width`` float64 columns kept by the piece ``owner``."""

    name: str
    width: int
    owner: str
    meaning: str
    fill: float = 0.0  # value of a fresh row (a new contact)
    # a vector on body 1 changes sign when the pair's bodies swap roles (body 1 becomes body 2,
    # as when particles are re-ordered and the pair list's i < j rule turns the pair round)
    on_body_1: bool = False


class HistoryLayout:
    """Named slots of a history table, in column order."""

    def __init__(self, *slots: Slot) -> None:
        self.slots = slots
        self.offsets: dict[str, int] = {}
        column = 0
        for slot in slots:
            self.offsets[slot.name] = column
            column += slot.width
        self.width = column
        self.swap_sign = np.ones(column)
        for slot in slots:
            if slot.on_body_1:
                start = self.offsets[slot.name]
                self.swap_sign[start : start + slot.width] = -1.0
        self.dtype = np.dtype(
            [(s.name, np.float64, (s.width,) if s.width > 1 else ()) for s in slots]
        )

    @property
    def names(self) -> list[str]:
        """Column names, one per float64 column (``shear_x`` ... for a 3-wide slot)."""
        names = []
        for slot in self.slots:
            if slot.width == 1:
                names.append(slot.name)
            else:
                names.extend(f"{slot.name}_{axis}" for axis in "xyz"[: slot.width])
        return names

    def offset(self, name: str) -> int:
        return self.offsets[name]

    def new(self, rows: int) -> np.ndarray:
        """A table of ``rows`` fresh rows, shape (rows, width)."""
        table = np.zeros((rows, self.width))
        for slot in self.slots:
            if slot.fill != 0.0:
                start = self.offsets[slot.name]
                table[:, start : start + slot.width] = slot.fill
        return table

    def named(self, table: np.ndarray) -> np.ndarray:
        """A structured view of ``table`` (..., width) with one field per slot (no copy)."""
        table = np.ascontiguousarray(table)
        return table.view(self.dtype)[..., 0]

    def adopt(self, table: np.ndarray, names: list[str]) -> np.ndarray:
        """``table`` (..., len(names)) whose columns are ``names``, laid out as this layout:
        columns matched by name; a column this layout has and ``names`` lacks takes its
        slot's fill value. Raises KeyError for a column this layout does not know."""
        names = list(names)
        if names == self.names:
            return table
        unknown = set(names) - set(self.names)
        if unknown:
            raise KeyError(f"history columns {sorted(unknown)} are not in this layout")
        out = self.new(int(np.prod(table.shape[:-1]))).reshape(*table.shape[:-1], self.width)
        for source, name in enumerate(names):
            out[..., self.names.index(name)] = table[..., source]
        return out


CONTACT_HISTORY = HistoryLayout(
    Slot("shear", 3, "pieces.shear_spring", "linear shear force on body 1 (N)", on_body_1=True),
    Slot("normal_force", 1, "pieces.incremental_normal_spring",
         "linear normal force F_n^l (N), for the incremental spring"),
    Slot("overlap", 1, "law: touch, part, idle (eq. 3.11)",
         "overlap at the last step (m); negative: gap; NaN: no last step", fill=np.nan),
    Slot("dashpot", 3, "pieces.dashpot_force",
         "dashpot force on body 1 at the last step (N), for the work integral (eq. 3.18)",
         on_body_1=True),
)  # fmt: skip
ROLLING_HISTORY = HistoryLayout(
    Slot("spring", 3, "effects.type_c_rolling", "rolling spring moment on body 1 (N m)",
         on_body_1=True),
    Slot("dashpot", 3, "effects.type_c_rolling",
         "rolling dashpot moment on body 1 at the last step (N m)", on_body_1=True),
)  # fmt: skip

# offsets read by compiled code (module-level ints are compile-time constants there)
H_SHEAR = CONTACT_HISTORY.offset("shear")
H_NORMAL_FORCE = CONTACT_HISTORY.offset("normal_force")
H_OVERLAP = CONTACT_HISTORY.offset("overlap")
H_DASHPOT = CONTACT_HISTORY.offset("dashpot")
N_HISTORY = CONTACT_HISTORY.width
R_SPRING = ROLLING_HISTORY.offset("spring")
R_DASHPOT = ROLLING_HISTORY.offset("dashpot")
N_ROLLING = ROLLING_HISTORY.width
