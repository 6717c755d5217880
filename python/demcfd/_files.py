"""Files written whole or not at all: a temporary file beside the target, renamed into place.

Every file demcfd writes (snapshots, the XDMF index, checkpoints, beds) goes through
:func:`atomic_path`, so a reader — or a run killed with SIGKILL mid-write — only ever sees the
old file or the new one, never a partial one. The temporary file gets the mode any other
program's new file would get (0666 less the umask), not ``mkstemp``'s private 0600.

In a run over several ranks (:mod:`demcfd.parallel`) every rank runs the same writing code —
what it reads of the simulation is a collective — but only rank 0's file is kept: the others
write into a scratch file that is removed, and every rank leaves the block once rank 0's file
is in place, so that any rank may read it next.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path

from . import parallel
from .errors import InputError

__all__ = ["atomic_bytes", "atomic_path"]


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


@contextlib.contextmanager
def atomic_path(target: str | os.PathLike[str], what: str = "output file") -> Iterator[Path]:
    """Yields a temporary path beside ``target`` to write; on leaving the block without an
    error it replaces ``target``, on an error (or an interrupt) it is removed.

    Raises :class:`InputError` naming ``what`` when ``target`` is a directory or its directory
    does not exist or cannot be written.
    """
    path = Path(target)
    if path.is_dir():
        raise InputError(f"invalid {what}: {str(path)!r} is a directory (allowed: a file path)")
    if not path.parent.is_dir():
        raise InputError(f"invalid {what}: {str(path)!r} (its directory does not exist)")
    keep = parallel.is_root()
    try:
        fd, name = tempfile.mkstemp(dir=path.parent if keep else None, prefix=f".{path.name}.")
    except OSError as e:
        raise InputError(
            f"invalid {what}: {str(path)!r} cannot be written ({e.strerror or e})"
        ) from e
    tmp = Path(name)
    try:
        os.fchmod(fd, 0o666 & ~_umask())
        os.close(fd)
        yield tmp
        if keep:
            os.replace(tmp, path)
        else:
            tmp.unlink()
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    parallel.barrier()


def atomic_bytes(target: str | os.PathLike[str], data: bytes, what: str = "output file") -> None:
    """Writes ``data`` to ``target`` through :func:`atomic_path`, synced to disk first."""
    with atomic_path(target, what) as tmp, open(tmp, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
