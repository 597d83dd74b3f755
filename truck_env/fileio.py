"""Reading input files bounded and writing result files whole or not at all.

Reading (``read_bounded``, ``load_json``): only regular files are read. The file is opened
with ``O_NONBLOCK`` and checked with ``fstat`` before a byte is read, so a FIFO, ``/dev/zero``,
``/dev/urandom`` or a directory is refused at once instead of blocking or filling memory; a
file larger than the caller's limit is refused before it is read; JSON nested deeper than
``MAX_DEPTH`` is refused (``RecursionError`` never escapes). Every refusal is a one-line
``ValueError`` naming the file (a missing file a ``FileNotFoundError``).

Writing (``check_output_path``, ``atomic_write``): a target that exists and is not a regular
file (a symlink, directory, FIFO, device node) is refused, never replaced; the directory must
exist and take a new file (probed with an unnamed temporary file). The content is written to
an unnamed file (Linux ``O_TMPFILE``) that gets a name only when it is complete: a new file is
linked under its own name (``linkat``), an existing one is replaced by linking the complete
file under a hidden ``.<name>.*.tmp`` name and renaming it over the target in the next system
call. So a kill while writing leaves nothing behind (only a kill between those two calls could
leave the hidden name), and a reader sees the old file or the complete new one. Where
``O_TMPFILE`` is not supported (or ``/proc`` is not mounted) the file is written under the
hidden name from the start, removed on any error, though not after a kill.
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import secrets
import stat
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

#: JSON and TOML inputs nested deeper than this are refused.
MAX_DEPTH = 64
#: Default size limit of an input file (bytes).
MAX_INPUT_BYTES = 64 * 2**20

_KINDS = (
    (stat.S_ISDIR, "a directory"),
    (stat.S_ISFIFO, "a FIFO"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISSOCK, "a socket"),
    (stat.S_ISLNK, "a symbolic link"),
)


def _kind(mode: int) -> str:
    return next((name for test, name in _KINDS if test(mode)), "not a regular file")


def read_bounded(path: str | os.PathLike, what: str, limit: int = MAX_INPUT_BYTES) -> bytes:
    """The bytes of a regular file of at most ``limit`` bytes; ``what`` names the file's role
    in messages (``"baseline"``, ``"label file"``)."""
    p = Path(path)
    try:
        fd = os.open(p, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0))
    except FileNotFoundError:
        raise FileNotFoundError(f"{what} not found: {p}") from None
    except OSError as e:
        raise ValueError(f"cannot read {what} {p}: {e.strerror or e}") from None
    try:
        st = os.fstat(fd)
        if stat.S_ISDIR(st.st_mode):
            raise ValueError(f"cannot read {what} {p}: Is a directory")
        if not stat.S_ISREG(st.st_mode):
            raise ValueError(f"cannot read {what} {p}: {_kind(st.st_mode)}, not a regular file")
        if st.st_size > limit:
            raise ValueError(f"{what} {p}: {st.st_size} bytes, limit {limit}")
        with os.fdopen(fd, "rb", closefd=False) as f:
            data = f.read(limit + 1)
    except OSError as e:
        raise ValueError(f"cannot read {what} {p}: {e.strerror or e}") from None
    finally:
        os.close(fd)
    if len(data) > limit:
        raise ValueError(f"{what} {p}: more than {limit} bytes")
    return data


def read_text_bounded(path: str | os.PathLike, what: str, limit: int = MAX_INPUT_BYTES) -> str:
    """``read_bounded`` decoded as UTF-8 (a ``ValueError`` naming the file otherwise)."""
    raw = read_bounded(path, what, limit)
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as e:
        raise ValueError(f"{what} {path}: not UTF-8 text ({e.reason} at byte {e.start})") from None


def check_depth(value: Any, where: str, limit: int = MAX_DEPTH) -> Any:
    """Refuses (``ValueError`` naming ``where``) a parsed JSON/TOML value nested deeper than
    ``limit``; iterative, so no depth is too deep to check."""
    stack = [(value, 1)]
    while stack:
        v, d = stack.pop()
        if isinstance(v, dict | list):
            if d > limit:
                raise ValueError(f"{where}: nested deeper than {limit} levels")
            stack.extend((c, d + 1) for c in (v.values() if isinstance(v, dict) else v))
    return value


def parse_json(text: str, where: str, *, depth: bool = True) -> Any:
    """``json.loads`` whose failures (syntax, too deep) are one-line ``ValueError``s naming
    ``where``. ``depth=False`` skips ``check_depth`` (only ``json.loads``'s own recursion limit
    holds) for a caller that checks the value's whole shape itself."""
    try:
        value = json.loads(text)
        return check_depth(value, where) if depth else value
    except RecursionError:
        raise ValueError(f"{where}: nested deeper than {MAX_DEPTH} levels") from None
    except json.JSONDecodeError as e:
        raise ValueError(
            f"{where}: invalid JSON at line {e.lineno} column {e.colno}: {e.msg}"
        ) from None


def load_json(path: str | os.PathLike, what: str, limit: int = MAX_INPUT_BYTES) -> Any:
    """A bounded JSON file (``read_text_bounded``, ``parse_json``)."""
    return parse_json(read_text_bounded(path, what, limit), f"{what} {path}")


# --------------------------------------------------------------------------- writing


def _probe_dir(d: Path) -> None:
    """Creates and drops an unnamed (or at once removed) file in ``d``: ``OSError`` if ``d``
    takes no new file."""
    flag = getattr(os, "O_TMPFILE", 0)
    if flag:
        try:
            os.close(os.open(d, flag | os.O_WRONLY, 0o600))
            return
        except OSError as e:
            if e.errno not in _NO_TMPFILE:
                raise
    fd, tmp = tempfile.mkstemp(dir=d, prefix=".truck-env-probe.", suffix=".tmp")
    os.close(fd)
    os.unlink(tmp)


# errno values meaning "this file system has no O_TMPFILE" (EISDIR on old kernels).
_NO_TMPFILE = {errno.EOPNOTSUPP, errno.EISDIR, errno.EINVAL}


def check_output_path(path: str | os.PathLike, flag: str) -> None:
    """Refuses, before any work, an output path that cannot be written as a new regular file:
    a missing directory, a directory that takes no new file, or a target that exists and is
    not a regular file (``ValueError`` naming ``flag`` and the path)."""
    p = Path(path)
    parent = p.absolute().parent
    if not parent.is_dir():
        raise ValueError(f"{flag}: directory not found: {parent} (for {p})")
    try:
        st = os.lstat(p)
    except FileNotFoundError:
        st = None
    except OSError as e:
        raise ValueError(f"{flag}: cannot write {p}: {e.strerror or e}") from None
    if st is not None and not stat.S_ISREG(st.st_mode):
        raise ValueError(
            f"{flag}: {p} exists and is {_kind(st.st_mode)}; refusing to replace it "
            "(give the path of a regular file)"
        )
    try:
        _probe_dir(parent)
    except OSError as e:
        raise ValueError(f"{flag}: cannot write {p}: {e.strerror or e}") from None


def _replace_checked(src: str, target: Path) -> None:
    """``os.replace(src, target)``, unless ``target`` has become something other than a
    regular file (then ``src`` is removed and an ``OSError`` raised)."""
    try:
        st = os.lstat(target)
    except FileNotFoundError:
        st = None
    if st is not None and not stat.S_ISREG(st.st_mode):
        os.unlink(src)
        raise IsADirectoryError(0, f"{target} is {_kind(st.st_mode)}, not replaced")
    try:
        os.replace(src, target)
    except BaseException:
        Path(src).unlink(missing_ok=True)
        raise


def _link_fd(fd: int, d: Path, name: str) -> None:
    """Gives the unnamed file ``fd`` the name ``d / name`` (``linkat`` with
    ``AT_SYMLINK_FOLLOW`` on ``/proc/self/fd/N``; a directory fd makes CPython call ``linkat``
    rather than ``link``, which would not follow the magic link)."""
    dfd = os.open(d, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    try:
        os.link(f"/proc/self/fd/{fd}", name, dst_dir_fd=dfd, follow_symlinks=True)
    finally:
        os.close(dfd)


@contextlib.contextmanager
def _unnamed(p: Path, mode: str) -> Iterator[IO[Any]]:
    d = p.absolute().parent
    fd = os.open(d, os.O_TMPFILE | os.O_WRONLY | getattr(os, "O_CLOEXEC", 0), 0o644)
    with os.fdopen(fd, mode, **({} if "b" in mode else {"encoding": "utf-8"})) as f:
        yield f
        f.flush()
        os.fchmod(fd, 0o644 & ~_umask())
        if not os.path.lexists(p):
            # A new file: linked under its own name in one step, no other name ever exists.
            try:
                _link_fd(fd, d, p.name)
                return
            except FileExistsError:
                pass
        # Replacing a file: a hidden name for the two system calls between link and rename.
        tmp = f".{p.name}.{secrets.token_hex(6)}.tmp"
        _link_fd(fd, d, tmp)
    _replace_checked(str(d / tmp), p)


def _umask() -> int:
    m = os.umask(0)
    os.umask(m)
    return m


@contextlib.contextmanager
def _named(p: Path, mode: str) -> Iterator[IO[Any]]:
    fd, tmp = tempfile.mkstemp(dir=p.absolute().parent, prefix=f".{p.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, mode, **({} if "b" in mode else {"encoding": "utf-8"})) as f:
            yield f
        os.chmod(tmp, 0o644 & ~_umask())
        _replace_checked(tmp, p)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _tmpfile_works(d: Path) -> bool:
    if not hasattr(os, "O_TMPFILE") or not os.path.isdir("/proc/self/fd"):
        return False
    try:
        os.close(os.open(d, os.O_TMPFILE | os.O_WRONLY, 0o600))
    except OSError:
        return False
    return True


@contextlib.contextmanager
def atomic_write(path: str | os.PathLike, mode: str = "w") -> Iterator[IO[Any]]:
    """A file object (``mode`` ``"w"``, UTF-8, or ``"wb"``) whose content replaces ``path``
    when the block ends without an error; on any error nothing is left and ``path`` is
    untouched. A ``path`` that is not a regular file is never replaced (``OSError``). The
    file gets mode 0644 (less the umask), as an ordinary write would."""
    p = Path(path)
    st = None
    with contextlib.suppress(FileNotFoundError):
        st = os.lstat(p)
    if st is not None and not stat.S_ISREG(st.st_mode):
        raise IsADirectoryError(0, f"{p} is {_kind(st.st_mode)}, not replaced")
    writer = _unnamed if _tmpfile_works(p.absolute().parent) else _named
    with writer(p, mode) as f:
        yield f


def write_bytes_atomic(path: str | os.PathLike, data: bytes | str, flag: str) -> None:
    """``data`` to ``path`` through ``atomic_write``; errors are a ``ValueError`` naming
    ``flag`` and the path."""
    p = Path(path)
    check_output_path(p, flag)
    try:
        with atomic_write(p, "w" if isinstance(data, str) else "wb") as f:
            f.write(data)
    except OSError as e:
        raise ValueError(f"{flag}: cannot write {p}: {e.strerror or e}") from None
