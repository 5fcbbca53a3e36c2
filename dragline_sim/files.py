"""The one way the project writes files: whole files appear at once, appends are whole lines.

A reader (or a resumed run) must never see half a file. Every writer here puts its bytes in a
temporary file in the destination's own folder (so the rename cannot cross a file system),
flushes and fsyncs it, renames it over the destination (atomic on POSIX) and fsyncs the folder
so the rename itself survives a power cut. A kill at any instant leaves either the old file or
the new one, never an empty or a torn one; at worst a stray ``.NAME.*.tmp`` is left beside it,
which no reader looks at.

JSON Lines files (sweep results, checkpoints of search records) are appended to, not rewritten:
:func:`append_json_line` writes one record and its newline in a single ``write`` call and
fsyncs; :func:`read_json_lines` treats a last line as torn only if it does not parse, so a valid
last record that lost its final newline is kept.

Output names that become folders or files (a run's ``name``, a report's) are single path
components of safe characters: :func:`check_output_name` refuses anything else with the reason,
so nothing is written outside the folder a user asked for.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import tempfile
from collections.abc import Callable, Iterable, Iterator, Mapping
from pathlib import Path
from typing import IO, Any

__all__ = [
    "OutputNameError",
    "append_json_line",
    "atomic_path",
    "check_output_name",
    "fsync_folder",
    "read_json_lines",
    "write_bytes",
    "write_csv_rows",
    "write_json",
    "write_text",
]

_TMP_SUFFIX = ".tmp"

# Fault injection (test/faults/): when set, called as ``hook(stage, path)`` at ``"written"``
# (the temporary file is complete and fsynced, not yet renamed) and ``"renamed"`` (renamed,
# the folder not yet fsynced), so a test can kill the process inside the rename window.
_fault_hook: Callable[[str, Path], None] | None = None


def _mode_for(path: Path) -> int:
    """The permissions the file should end with: those of the file it replaces, or what a
    plain ``open(path, "w")`` would give (``0o666`` less the umask; ``mkstemp`` gives 0600)."""
    try:
        return path.stat().st_mode & 0o7777
    except FileNotFoundError:
        umask = os.umask(0)
        os.umask(umask)
        return 0o666 & ~umask


def fsync_folder(folder: str | Path) -> None:
    """Force a folder's entries (a rename, a new file) to disk."""
    try:
        fd = os.open(folder, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    except OSError:
        return  # a folder that cannot be opened read-only (some file systems): nothing to do
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on a clean exit it is fsynced and renamed over
    ``path``, on an exception it is removed and ``path`` is left as it was.

    For libraries that insist on writing by file name (``savefig``, ``np.savez``, an MCAP
    writer): give them the yielded path. Its name ends in the destination's own suffix, so
    libraries that pick a format by suffix pick the right one.
    """
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    folder.mkdir(parents=True, exist_ok=True)
    fd, tmp_name = tempfile.mkstemp(
        prefix=f".{path.name}.", suffix=f"{_TMP_SUFFIX}{path.suffix}", dir=folder
    )
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        yield tmp
        if not tmp.exists():
            raise FileNotFoundError(f"nothing was written to the temporary file for {path}")
        os.chmod(tmp, _mode_for(path))
        with open(tmp, "rb+") as handle:
            os.fsync(handle.fileno())
        if _fault_hook is not None:
            _fault_hook("written", path)
        os.replace(tmp, path)
        if _fault_hook is not None:
            _fault_hook("renamed", path)
        fsync_folder(folder)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        raise


def write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` as the whole of ``path``, atomically."""
    path = Path(path)
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as handle:
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
    return path


def write_text(path: str | Path, text: str, *, encoding: str = "utf-8") -> Path:
    """Write ``text`` as the whole of ``path``, atomically (newlines as given: no translation)."""
    return write_bytes(path, text.encode(encoding))


def write_json(path: str | Path, value: Any, *, indent: int | None = 2, **dumps: Any) -> Path:
    """Write ``value`` as JSON (with a final newline), atomically."""
    return write_text(path, json.dumps(value, indent=indent, **dumps) + "\n")


def write_csv_rows(path: str | Path, rows: Iterable[Iterable[Any]]) -> Path:
    """Write CSV rows (``\\n`` line ends) as the whole of ``path``, atomically."""
    import csv
    import io

    buffer = io.StringIO()
    csv.writer(buffer, lineterminator="\n").writerows(rows)
    return write_text(path, buffer.getvalue())


def append_json_line(handle: IO[str], record: Mapping[str, Any], **dumps: Any) -> None:
    """Append one record as a JSON line: the line and its newline in one ``write``, then fsync.

    ``handle`` is open for appending (``"a"``), so every write lands at the end of the file even
    if another writer appended meanwhile.
    """
    line = json.dumps(record, **dumps)
    if "\n" in line:
        raise ValueError("a JSON Lines record must not contain a newline")
    handle.write(line + "\n")
    handle.flush()
    os.fsync(handle.fileno())


def read_json_lines(data: bytes, what: str = "JSON record") -> tuple[list[Any], int, bool]:
    """Parse JSON Lines bytes: ``(values, sound_bytes, torn)``.

    ``sound_bytes`` is the length of the prefix made of whole records (each with its newline);
    a last line that does not end in a newline but parses is kept, and counted as sound once a
    newline is added (``torn`` is False for it). ``torn`` is True only when the last line does
    not parse: a record cut short by a kill. A line before the last that does not parse raises
    ``ValueError`` naming it: that is corruption, not a kill.
    """
    lines = data.split(b"\n")
    values: list[Any] = []
    sound = 0
    for number, line in enumerate(lines, start=1):
        last = number == len(lines)
        if not line.strip():
            if not last:
                sound += len(line) + 1
            continue
        try:
            value = json.loads(line)
        except ValueError as err:
            if last or (number == len(lines) - 1 and not lines[-1].strip()):
                return values, sound, True
            raise ValueError(f"line {number} is not a {what} ({err})") from err
        values.append(value)
        sound += len(line) + (0 if last else 1)
    return values, sound, False


_SAFE_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]*")


class OutputNameError(ValueError):
    """An output name that is not one safe path component."""


def check_output_name(name: Any, what: str = "name") -> str:
    """``name`` if it is a single path component of safe characters, else ``OutputNameError``.

    Safe: letters, digits, ``.``, ``_`` and ``-``, starting with a letter or digit, at most 100
    characters. So no ``/`` or ``\\``, no ``..``, no absolute path, no empty name, no hidden
    file: whatever is named is written inside the folder the user gave.
    """
    if not isinstance(name, str):
        raise OutputNameError(f"{what} must be a string, got {type(name).__name__}")
    if not name:
        raise OutputNameError(f"{what} is empty; give a name for the output folder")
    reason = None
    if "/" in name or "\\" in name:
        reason = "it contains a path separator"
    elif name in {".", ".."}:
        reason = "it names a parent or the current folder"
    elif len(name) > 100:
        reason = "it is longer than 100 characters"
    elif not _SAFE_NAME.fullmatch(name):
        reason = "use letters, digits, '.', '_' and '-', starting with a letter or digit"
    if reason:
        raise OutputNameError(
            f"{what} {name!r} is not a single safe path component ({reason}); outputs are "
            "written only inside the folder you give"
        )
    return name
