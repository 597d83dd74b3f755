"""Writing result files whole or not at all: a temporary file in the same directory, then
``os.replace``, so a reader sees the old file or the complete new one, never a part."""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any


@contextlib.contextmanager
def atomic_write(path: str | os.PathLike, mode: str = "w") -> Iterator[IO[Any]]:
    """A file object (``mode`` ``"w"``, UTF-8, or ``"wb"``) whose content replaces ``path``
    when the block ends without an error; on any error the temporary file is removed and
    ``path`` is untouched. The file gets mode 0644, as an ordinary write would."""
    p = Path(path)
    fd, tmp = tempfile.mkstemp(dir=p.absolute().parent, prefix=f".{p.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, mode, **({} if "b" in mode else {"encoding": "utf-8"})) as f:
            yield f
        os.chmod(tmp, 0o644)
        os.replace(tmp, p)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
