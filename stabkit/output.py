"""Writing outputs (report, CSV): write what the user named, never replace what is not ours.

Every file stabkit writes goes through :func:`check_target` (before any long
computation, so a bad path fails in milliseconds) and :func:`write_output`.
What happens depends on what the path *is*, after following symlinks:

* a regular file, or nothing yet: written to a temporary file in the same
  folder, flushed to disk, then renamed over the target (:func:`os.replace`),
  so the target is either the old file or the whole new one. An existing
  file keeps its permission bits (and, for root, its owner). A symlink stays
  a symlink: the file it points to is replaced.
* a FIFO, a character device (``/dev/null``, a terminal) or ``-`` (stdout),
  and the process's own descriptors (``/dev/stdout``, ``/dev/fd/N``,
  ``/proc/self/fd/N`` or a link to one): opened and written to directly,
  streaming; nothing is created, renamed or removed.
* a directory, a block device, a socket, an empty path, or a path whose
  folder does not exist: refused. Only the report's default location
  (``reports/NAME.html``) may create its folder.

Temporary files are named ``.NAME.stabkit-HOST-PID-XXXXXXXX.tmp`` beside the
target ``NAME``. A process killed (SIGKILL, power loss) while writing leaves
one behind; the next write of the same target removes every such file whose
HOST is this machine and whose PID is no longer running.

Write errors (a full disk ``ENOSPC``, ``EIO``, a reader that went away
``EPIPE``) become :class:`~stabkit.errors.OutputError`, and the temporary
file is removed.
"""
from __future__ import annotations

import dataclasses
import errno
import os
import re
import secrets
import socket
import stat
import sys
from typing import IO, Iterable

from .errors import OutputError

__all__ = ["Target", "check_target", "write_output", "OutputError"]

#: Kinds written through a temporary file and a rename.
FILE_KINDS = ("file", "new")

# A path naming one of this process's descriptors (what /dev/stdout links to).
_FD_PATH = re.compile(r"^/(?:proc/(?:self|thread-self|(?P<pid>\d+))|dev)/fd/(?P<fd>\d+)$")
_MAX_NAME = 255  # bytes in one path component (ext4, xfs, tmpfs, btrfs)


@dataclasses.dataclass(frozen=True)
class Target:
    """Where an output goes, as classified by :func:`check_target`.

    Attributes
    ----------
    path : str
        The path as the user gave it (for messages).
    kind : str
        ``"file"`` (an existing regular file), ``"new"`` (nothing there yet),
        ``"fifo"``, ``"char"`` (a character device) or ``"fd"`` (``-`` or one
        of this process's descriptors).
    real : str
        What is written: the resolved file (``file``/``new``), the path
        itself (``fifo``/``char``), or ``""`` (``fd``).
    fd : int or None
        The descriptor of an ``fd`` target (1 for ``-``).
    option : str or None
        The command-line option the path came from, for messages.
    create_parent : bool
        The folder may be created (the report's default location only).
    """

    path: str
    kind: str
    real: str
    fd: int | None = None
    option: str | None = None
    create_parent: bool = False

    @property
    def is_file(self) -> bool:
        """True when the output is a regular file (replaced atomically)."""
        return self.kind in FILE_KINDS

    @property
    def is_stdout(self) -> bool:
        """True when the output is this process's stdout (``-``, ``/dev/stdout``...)."""
        return self.kind == "fd" and self.fd == 1


def check_target(path: str | os.PathLike | Target, option: str | None = None, *,
                 create_parent: bool = False) -> Target:
    """Classify ``path`` and check now that it can be written.

    Parameters
    ----------
    path : str, path-like or Target
        The output path; ``-`` is stdout. A :class:`Target` is checked again
        (the file system may have changed since).
    option : str, optional
        The option the path came from (``"-o"``, ``"--csv"``), named in errors.
    create_parent : bool
        Allow a missing folder (created at write time). Only for default
        locations: a path the user typed must have an existing folder.

    Returns
    -------
    Target

    Raises
    ------
    OutputError
        Empty path, a directory, a block device or socket, a missing or
        unwritable folder, an unwritable file.
    """
    if isinstance(path, Target):
        option = path.option if option is None else option
        create_parent = path.create_parent
        path = path.path
    text = os.fspath(path)
    if not isinstance(text, str) or text == "":
        raise OutputError(option, text, "expected a file name or '-' (stdout)")
    if text == "-":
        return Target(text, "fd", "", 1, option)
    fd = _own_descriptor(text)
    if fd is not None:
        try:
            os.fstat(fd)
        except OSError:
            raise OutputError(option, text, f"descriptor {fd} is not open") from None
        return Target(text, "fd", "", fd, option)
    try:
        st = os.stat(text)  # follows symlinks: a link is treated as what it points to
    except (FileNotFoundError, NotADirectoryError):  # the folder check below says which
        st = None
    except OSError as exc:
        raise OutputError(option, text, f"cannot write ({_reason(exc)})") from None
    if st is None:
        real = os.path.realpath(text)  # a dangling link: create the file it names
        _check_folder(text, real, option, create_parent)
        return Target(text, "new", real, None, option, create_parent)
    mode = st.st_mode
    if stat.S_ISREG(mode):
        real = os.path.realpath(text)
        if not os.access(real, os.W_OK):
            raise OutputError(option, text, "cannot write: the file is read-only")
        _check_folder(text, real, option, False)
        return Target(text, "file", real, None, option, create_parent)
    if stat.S_ISFIFO(mode) or stat.S_ISCHR(mode):
        if not os.access(text, os.W_OK):
            raise OutputError(option, text, "cannot write (Permission denied)")
        return Target(text, "fifo" if stat.S_ISFIFO(mode) else "char", text, None, option)
    if stat.S_ISDIR(mode):
        raise OutputError(option, text, "is a directory; expected a file name")
    what = "a block device" if stat.S_ISBLK(mode) else "a socket" if stat.S_ISSOCK(mode) else "not a file"
    raise OutputError(option, text, f"is {what}; stabkit writes regular files, FIFOs, character devices "
                      "and '-' (stdout)")


def write_output(target: str | os.PathLike | Target, data: str | bytes | Iterable[str],
                 option: str | None = None) -> Target:
    """Write ``data`` (one string, one ``bytes`` object, or an iterable of string chunks) to ``target``.

    Regular files and new files are replaced atomically (see the module
    docstring); FIFOs, character devices and descriptors are streamed to.
    Text is UTF-8, line endings as given; ``bytes`` (e.g. a PNG) are written as they are.

    Returns
    -------
    Target
        The target as written (classified again just before writing).

    Raises
    ------
    OutputError
        The target cannot be written, or writing failed (e.g. ``ENOSPC``);
        a regular target is then left as it was and no temporary file remains.
    """
    t = check_target(target, option)
    binary = isinstance(data, (bytes, bytearray))
    chunks = (data,) if isinstance(data, (str, bytes, bytearray)) else data
    if t.is_file:
        _replace(t, chunks, binary)
    else:
        _stream(t, chunks, binary)
    return t


# ---------------------------------------------------------------------------
# checks
# ---------------------------------------------------------------------------
def _own_descriptor(path: str) -> int | None:
    """The descriptor N when ``path`` (or a chain of links from it) names /proc/self/fd/N."""
    p = os.path.abspath(path)
    for _ in range(40):  # the kernel's own limit on nested links
        m = _FD_PATH.match(p)
        if m and (m.group("pid") is None or int(m.group("pid")) == os.getpid()):
            return int(m.group("fd"))
        if not os.path.islink(p):
            return None
        try:
            p = os.path.normpath(os.path.join(os.path.dirname(p), os.readlink(p)))
        except OSError:
            return None
    return None


def _check_folder(path: str, real: str, option: str | None, create_parent: bool) -> None:
    """The folder of ``real`` exists and a file can be created in it (probe file, removed)."""
    folder = os.path.dirname(real) or "."
    if create_parent:
        probe = folder
        while not os.path.lexists(probe):
            probe = os.path.dirname(probe)
        if not os.path.isdir(probe) or not os.access(probe, os.W_OK):
            raise OutputError(option, path, f"cannot write: cannot create folder {folder!r} in {probe!r}")
        if probe != folder:
            return  # created at write time
    elif not os.path.lexists(folder):
        raise OutputError(option, path, f"cannot write: folder {folder!r} does not exist")
    if not os.path.isdir(folder):
        raise OutputError(option, path, f"cannot write: {folder!r} is not a folder")
    # os.access says yes to root everywhere; creating a file is the real test (read-only
    # mounts, /proc, permissions)
    try:
        fd, tmp = _create_temp(real)
    except OSError as exc:
        raise OutputError(option, path, f"cannot write in folder {folder!r} ({_reason(exc)})") from None
    os.close(fd)
    os.unlink(tmp)


# ---------------------------------------------------------------------------
# writing
# ---------------------------------------------------------------------------
def _open_mode(binary: bool) -> dict:
    return {"mode": "wb"} if binary else {"mode": "w", "encoding": "utf-8", "newline": ""}


def _replace(t: Target, chunks: Iterable, binary: bool = False) -> None:
    folder = os.path.dirname(t.real) or "."
    try:
        if t.create_parent:
            os.makedirs(folder, exist_ok=True)
        _clean_stale(t.real)
        fd, tmp = _create_temp(t.real)
    except OSError as exc:
        raise OutputError(t.option, t.path, f"cannot write in folder {folder!r} ({_reason(exc)})") from None
    try:
        try:
            old = os.stat(t.real)
        except FileNotFoundError:
            old = None
        if old is None:  # a new file gets the mode any new file gets (the temporary file was 0600)
            umask = os.umask(0)
            os.umask(umask)
            os.fchmod(fd, 0o666 & ~umask)
        else:  # keep the existing file's permissions (and owner, where we may)
            os.fchmod(fd, stat.S_IMODE(old.st_mode))
            if os.geteuid() == 0 and (old.st_uid, old.st_gid) != (os.geteuid(), os.getegid()):
                os.fchown(fd, old.st_uid, old.st_gid)
        with os.fdopen(fd, **_open_mode(binary)) as fh:
            fd = -1
            for chunk in chunks:
                fh.write(chunk)
            fh.flush()
            os.fsync(fh.fileno())  # a full disk shows here at the latest, before the rename
        os.replace(tmp, t.real)
    except BaseException as exc:
        if fd >= 0:
            os.close(fd)
        try:
            os.unlink(tmp)
        except OSError:
            pass
        if isinstance(exc, OSError):
            raise OutputError(t.option, t.path, f"cannot write ({_reason(exc)}); left as it was") from None
        raise


def _stream(t: Target, chunks: Iterable, binary: bool = False) -> None:
    fh: IO
    own = True
    try:
        if t.kind == "fd" and t.fd in (1, 2):
            fh = sys.stdout if t.fd == 1 else sys.stderr  # keep order with what else goes there
            if binary:
                fh.flush()
                fh = fh.buffer
            own = False
        elif t.kind == "fd":
            fh = os.fdopen(os.dup(t.fd), **_open_mode(binary))
        else:
            fd = os.open(t.real, os.O_WRONLY | os.O_NOCTTY)  # a FIFO blocks here until a reader opens it
            kind = os.fstat(fd).st_mode
            if not (stat.S_ISFIFO(kind) or stat.S_ISCHR(kind)):  # replaced since the check: do not overwrite
                os.close(fd)
                raise OutputError(t.option, t.path, "changed into a regular file while stabkit ran; not written")
            fh = os.fdopen(fd, **_open_mode(binary))
        try:
            for chunk in chunks:
                fh.write(chunk)
            fh.flush()
        finally:
            if own:
                fh.close()
    except OSError as exc:
        if exc.errno == errno.EPIPE and t.kind == "fd" and t.fd == 1:
            _silence_stdout()
        raise OutputError(t.option, t.path, f"cannot write ({_reason(exc)})") from None


def _silence_stdout() -> None:
    """After EPIPE on stdout, point fd 1 at /dev/null so the exit-time flush does not fail again."""
    try:
        if sys.stdout.fileno() == 1:
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, 1)
            os.close(devnull)
    except (OSError, ValueError, AttributeError):  # stdout replaced (tests, notebooks)
        pass


# ---------------------------------------------------------------------------
# temporary files
# ---------------------------------------------------------------------------
def _temp_prefix(real: str) -> str:
    """``.NAME.stabkit-HOST-`` beside ``real``, NAME shortened so the whole name fits one component."""
    host = re.sub(r"[^A-Za-z0-9.]", "_", socket.gethostname())[:64] or "host"
    head = f".stabkit-{host}-"
    room = _MAX_NAME - len(head) - len("..") - 30  # PID (up to 10), token (8), '.tmp', separators
    name = os.path.basename(real).encode("utf-8", "surrogateescape")[:room].decode("utf-8", "ignore")
    return os.path.join(os.path.dirname(real), f".{name}{head}")


def _create_temp(real: str) -> tuple[int, str]:
    prefix = _temp_prefix(real)
    for _ in range(100):
        tmp = f"{prefix}{os.getpid()}-{secrets.token_hex(4)}.tmp"
        try:
            # 0o600 while being written; the final mode is set before the rename
            return os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW, 0o600), tmp
        except FileExistsError:
            continue
    raise FileExistsError(errno.EEXIST, "no free temporary file name", prefix)


def _clean_stale(real: str) -> None:
    """Remove temporary files of ``real`` left by processes of this machine that no longer run."""
    prefix = _temp_prefix(real)
    folder, start = os.path.split(prefix)
    pattern = re.compile(re.escape(start) + r"(\d+)-[0-9a-f]{8}\.tmp")
    try:
        names = os.listdir(folder or ".")
    except OSError:
        return
    for name in names:
        m = pattern.fullmatch(name)
        if m and not _alive(int(m.group(1))):
            try:
                os.unlink(os.path.join(folder, name))
            except OSError:
                pass


def _alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError):
        return True  # another user's process (or not a PID we can ask about): leave it
    return True


def _reason(exc: OSError) -> str:
    return exc.strerror or str(exc)

