"""Writing output so that a failed run leaves nothing half-written.

Files are written to a temporary sibling and renamed into place.  An output
folder is built as a temporary sibling folder and swapped in only when every
file in it is complete; an existing folder of that name is replaced whole.
"""

from __future__ import annotations

import contextlib
import errno
import os
import shutil
import stat
import tempfile
from pathlib import Path
from typing import Iterator

from .errors import UserInputError


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


# mkstemp/mkdtemp create private (0600/0700) entries; finished output gets the usual modes.
_FILE_MODE = 0o666 & ~_umask()
_DIR_MODE = 0o777 & ~_umask()


def write_text_atomic(path: str | Path, text: str, *, newline: str | None = None) -> None:
    """Writes ``text`` as UTF-8; ``newline`` translates every "\\n" (for example "\\r\\n")."""
    if newline not in (None, "", "\n"):
        text = text.replace("\n", newline)
    write_bytes_atomic(path, text.encode("utf-8"))


def _special_file(path: str | Path) -> str | None:
    """What ``path`` is when it exists as something a rename must not replace (a device, a pipe,
    a socket), else None.  Renaming over /dev/full as root would replace the device itself."""
    try:
        mode = os.stat(path).st_mode
    except OSError:
        return None
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    if stat.S_ISFIFO(mode):
        return "a named pipe"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return None


def write_bytes_atomic(path: str | Path, data: bytes) -> None:
    path = Path(path)
    special = _special_file(path)
    if special is not None:
        raise UserInputError(f"is {special}, not a file; give the name of a file to write", file=path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.chmod(tmp, _FILE_MODE)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


@contextlib.contextmanager
def atomic_output_dir(path: str | Path) -> Iterator[Path]:
    """Yields a temporary folder; on success it becomes ``path`` (replacing any old one)."""
    path = Path(path).absolute()
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent))
    try:
        yield tmp
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    os.chmod(tmp, _DIR_MODE)
    old = None
    if path.exists():
        old = Path(tempfile.mkdtemp(prefix=f".{path.name}.", suffix=".old", dir=path.parent))
        os.rmdir(old)
        os.replace(path, old)
    os.replace(tmp, path)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def check_writable_parents(path: str | Path, *, error: type[Exception] | None = None) -> None:
    """Refuses, before any work, a ``path`` whose folders cannot be there or be made.

    From the root down, every folder of ``path`` that exists must be a folder (not a file, not a
    symbolic-link loop or a link to nowhere); the last one that exists must be writable (the
    rest are created).
    """
    error = error or UserInputError
    path = Path(path)  # its folders as the user wrote them (relative ones start at the current folder)
    last = Path(path.anchor or ".")
    for folder in reversed(path.parents):
        try:
            os.stat(folder)
        except FileNotFoundError:
            if os.path.islink(folder):
                raise error(f"cannot write here: {str(folder)!r} is a symbolic link to nothing", file=path) from None
            break  # the rest does not exist yet and will be created
        except OSError as exc:
            what = "a symbolic-link loop" if exc.errno == errno.ELOOP else f"unusable ({exc.strerror})"
            raise error(f"cannot write here: {str(folder)!r} is {what}", file=path) from None
        if not os.path.isdir(folder):
            raise error(f"cannot write here: {str(folder)!r} is a file, not a folder", file=path)
        last = folder
    if not os.access(last, os.W_OK | os.X_OK):
        raise error(f"cannot write here: folder {str(last)!r} is not writable", file=path)


def check_output_file(path: str | Path, *, error: type[Exception] | None = None) -> None:
    """Refuses, before any work, an output file that could not be written: an existing folder of
    that name, or a path under a file or a symbolic-link loop."""
    error = error or UserInputError
    check_writable_parents(path, error=error)
    if os.path.isdir(path):
        raise error("is a folder; give the name of a file to write", file=path)
    special = _special_file(path)
    if special is not None:
        raise error(f"is {special}, not a file; give the name of a file to write", file=path)


def safe_child(folder: Path, name: str) -> Path:
    """``folder/name``, refusing any name that would leave ``folder``."""
    child = (folder / name).resolve()
    if child.parent != folder.resolve():
        raise UserInputError(f"{name!r} would leave the output folder {str(folder)!r}", key="name")
    return child


def check_replaceable_dir(path: str | Path, *, what: str, allowed, marker: str | None = None,
                          error: type[Exception] | None = None) -> None:
    """Refuses an output folder whose whole replacement would destroy anything but our own output.

    ``path`` may be missing or empty; otherwise every file in it (``allowed(relative_posix_path)``)
    must be one this kind of output writes, and ``marker`` (when given) must be there.  ``-o .``
    or ``-o ~/missions`` would otherwise delete the user's own files.
    """
    from .errors import UserInputError

    error = error or UserInputError
    path = Path(path)
    check_writable_parents(path, error=error)
    if not path.exists() and not path.is_symlink():
        return
    if path.is_symlink() or not path.is_dir():
        raise error("exists and is not a folder; choose another output folder", file=path)
    entries = sorted(path.rglob("*"))
    if not entries:
        return
    foreign = [e.relative_to(path).as_posix() for e in entries
               if e.is_symlink() or not (e.is_dir() or (e.is_file() and allowed(e.relative_to(path).as_posix())))]
    if foreign or (marker is not None and not (path / marker).is_file()):
        detail = f"it holds {foreign[0]!r}" if foreign else f"it has no {marker}"
        raise error(f"exists and is not {what} folder ({detail}); it would be replaced whole, "
                    "so choose a new folder or empty this one", file=path)
