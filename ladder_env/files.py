"""Writing output files so that an interrupted run leaves no half-written file behind."""

from __future__ import annotations

import os
import pathlib
import shutil
import tempfile
from collections.abc import Callable


def write_atomically(path: str | os.PathLike, write: Callable[[pathlib.Path], None]) -> None:
    """Calls ``write(temporary_path)`` for a file in ``path``'s folder, then renames it over
    ``path``; on any error (an interrupt included) the temporary file is removed."""
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}-", suffix=path.suffix)
    os.close(fd)
    try:
        write(pathlib.Path(tmp))
        os.chmod(tmp, 0o644)  # mkstemp makes it private
        os.replace(tmp, path)
    except BaseException:
        pathlib.Path(tmp).unlink(missing_ok=True)
        raise


def replace_directory_atomically(path: str | os.PathLike,
                                 write: Callable[[pathlib.Path], None]) -> None:
    """Like :func:`write_atomically` for a directory: ``write`` fills a temporary directory
    beside ``path``, which then takes ``path``'s name (an existing ``path`` is replaced)."""
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = pathlib.Path(tempfile.mkdtemp(dir=path.parent, prefix=f".{path.name}-"))
    try:
        write(tmp)
        os.chmod(tmp, 0o755)
        if path.exists():
            old = pathlib.Path(tempfile.mkdtemp(dir=path.parent, prefix=f".{path.name}-old-"))
            os.replace(path, old / path.name)
            os.replace(tmp, path)
            shutil.rmtree(old)
        else:
            os.replace(tmp, path)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
