"""File input and output that fails cleanly.

* Atomic output: write to a temporary file beside the target, then rename, so that readers see
  the old file or the whole new one.  The new file gets the mode of the file it replaces (or
  ``0666`` less the umask for a new one), and a symbolic link is written through to its target.
* Bounded input: :func:`read_bounded` reads regular files only (not a FIFO, which would block,
  nor ``/dev/zero``, which never ends) and at most a given number of bytes.
* :func:`check_outputs`: an output that is (or resolves to) one of a command's inputs is refused
  before anything is written.
* :class:`ExclusiveLock`: an OS lock (``flock``) on a lock file, so that two runs never share a
  folder.
* :func:`stored_zip_problem`: the one check of the archives this package reads (policy files,
  checkpoints) before any member is inflated.

Errors of the operating system stay :class:`OSError` here, with the path in their ``filename``;
the command line reports them on one line.
"""

from __future__ import annotations

import errno
import json
import math
import os
import re
import stat
import tempfile
import threading
import zipfile
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping, NamedTuple

from .errors import ArgumentError, SlampilotError

_UMASK_LOCK = threading.Lock()


def _umask() -> int:
    """The process's umask, read from ``/proc/self/status`` where Linux has it. Elsewhere
    ``os.umask`` is the only reader, and it sets the mask while it reads it: for that instant
    another thread's new files would get 0o022's permissions, so that is the fallback only."""
    try:
        with open("/proc/self/status", encoding="ascii") as f:
            for line in f:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    with _UMASK_LOCK:
        mask = os.umask(0o022)
        os.umask(mask)
    return mask


def write_target(path: str | Path) -> Path:
    """The file a write to ``path`` replaces: ``path`` itself, or the target of a symbolic link
    (followed to the end)."""
    path = Path(path)
    if path.is_symlink():
        return Path(os.path.realpath(path))
    return path


def _new_mode(target: Path) -> int:
    """The mode of the file ``target`` is replaced by: the old file's, or 0666 less the umask."""
    try:
        return stat.S_IMODE(os.stat(target).st_mode)
    except OSError:
        return 0o666 & ~_umask()


def _with_path(exc: OSError, path: Path) -> OSError:
    """``exc`` with the path it concerns (a failed write names no file)."""
    if exc.filename is None and exc.errno is not None:
        return type(exc)(exc.errno, exc.strerror, str(path))
    return exc


def _atomic(path: str | Path, write: Callable[[str, int], None], suffix: str = ".tmp") -> None:
    target = write_target(path)
    tmp = None
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        if target.is_dir():
            raise IsADirectoryError(errno.EISDIR, os.strerror(errno.EISDIR), str(target))
        if target.exists() and not target.is_file():
            # A device, pipe or socket: renaming a new file over it would replace the node.
            raise NotRegularFileError(errno.EINVAL, "not a regular file (a device, pipe or "
                                                    "socket)", str(target))
        mode = _new_mode(target)
        fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=suffix, dir=target.parent)
        try:
            os.fchmod(fd, mode)
        except OSError:
            pass
        write(tmp, fd)
        os.replace(tmp, target)
        tmp = None
    except OSError as exc:
        raise _with_path(exc, target) from None
    finally:
        if tmp is not None and os.path.lexists(tmp):
            try:
                os.unlink(tmp)
            except OSError:
                pass


def atomic_write_bytes(path: str | Path, data: bytes) -> None:
    """Write ``data`` to ``path`` so that readers see either the old file or the whole new one.

    Raises
    ------
    OSError
        With the target in its ``filename``; the old file is then untouched.
    """

    def write(tmp: str, fd: int) -> None:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())

    _atomic(path, write)


def atomic_write_text(path: str | Path, text: str) -> None:
    atomic_write_bytes(path, text.encode("utf-8"))


def atomic_write_json(path: str | Path, obj: Any) -> None:
    """Write ``obj`` as JSON; a non-finite number is refused (JSON has none).

    Raises
    ------
    SlampilotError
        ``obj`` holds NaN or an infinity: nothing is written.
    """
    try:
        text = json.dumps(obj, indent=2, sort_keys=False, allow_nan=False)
    except ValueError as exc:
        raise SlampilotError(f"{path}: not written: the result holds a non-finite number "
                             f"({exc})") from None
    atomic_write_text(path, text + "\n")


def _reject_constant(name: str):
    raise ValueError(f"non-finite number {name} in JSON")


def loads_finite_json(data: str | bytes) -> Any:
    """``json.loads`` that refuses ``NaN`` and the infinities, which Python's reader accepts
    and JSON does not have (the twin of :func:`atomic_write_json`'s ``allow_nan=False``).

    Raises
    ------
    ValueError
        Not JSON (:class:`json.JSONDecodeError`), a non-finite number, or bytes that are not
        UTF-8 (:class:`UnicodeDecodeError`).
    RecursionError
        Nested too deeply.
    """
    return json.loads(data, parse_constant=_reject_constant)


def atomic_save_figure(path: str | Path, save: Callable[[str], None]) -> None:
    """Call ``save(tmp_path)`` (e.g. ``fig.savefig``) and rename the result into place."""
    target = write_target(path)

    def write(tmp: str, fd: int) -> None:
        os.close(fd)
        save(tmp)

    _atomic(path, write, suffix=target.suffix)


# -- bounded input ---------------------------------------------------------------------------------

class NotRegularFileError(OSError):
    """A path that is not a regular file (a folder, a FIFO, a device)."""


class FileTooLargeError(OSError):
    """A file larger than the reader accepts."""


def _kind(mode: int) -> str:
    if stat.S_ISDIR(mode):
        return "a folder"
    if stat.S_ISFIFO(mode):
        return "a FIFO"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a regular file"


def open_regular(path: str | Path, mode: str = "rb", **kw):
    """Open a regular file for reading, without blocking on a FIFO.

    Raises
    ------
    NotRegularFileError
        A folder, FIFO, device or socket (message: what it is).
    OSError
        The file cannot be opened.
    """
    path = Path(path)
    fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            kind = _kind(st.st_mode)
            if kind != "not a regular file":
                kind = f"{kind}, not a regular file"
            raise NotRegularFileError(errno.EINVAL, kind, str(path))
        os.set_blocking(fd, True)
        f = os.fdopen(fd, mode, **kw)
    except BaseException:
        os.close(fd)
        raise
    return f


def read_bounded(path: str | Path, limit: int) -> bytes:
    """The bytes of the regular file ``path``, at most ``limit`` of them.

    Reads in blocks and stops past ``limit``, so a file whose size is not known in advance
    (``/proc``) cannot exhaust memory either.

    Raises
    ------
    NotRegularFileError
        A folder, FIFO or device.
    FileTooLargeError
        More than ``limit`` bytes.
    OSError
        Any other failure to open or read.
    """
    with open_regular(path, "rb") as f:
        size = os.fstat(f.fileno()).st_size
        if size > limit:
            raise FileTooLargeError(errno.EFBIG, f"larger than {limit} bytes", str(path))
        chunks = []
        total = 0
        while True:
            block = f.read(min(1 << 20, limit + 1 - total))
            if not block:
                break
            chunks.append(block)
            total += len(block)
            if total > limit:
                raise FileTooLargeError(errno.EFBIG, f"larger than {limit} bytes", str(path))
    return b"".join(chunks)


def read_input(path: str | Path, limit: int, what: str, error: type) -> bytes:
    """:func:`read_bounded`, every failure raised as ``error(f"{what}: {path}: ...")`` (one
    line: no such file, not a regular file, too large, or why it cannot be read)."""
    try:
        return read_bounded(path, limit)
    except FileNotFoundError:
        raise error(f"{what}: {path}: no such file") from None
    except NotRegularFileError as exc:
        raise error(f"{what}: {path}: {exc.strerror}") from None
    except OSError as exc:
        raise error(f"{what}: {path}: cannot read ({describe_os_error(exc)})") from None


def stored_zip_problem(infos, size: int) -> str | None:
    """Why an archive of ``size`` bytes with the members ``infos`` is refused, or None.

    The package writes its archives uncompressed (policy files, checkpoints), so every member
    must be stored and no larger than the archive itself: a crafted member that would inflate
    far past the file (a zip bomb) is refused before it is read, and reading a member takes no
    more memory than the file.  Duplicate names are refused too (which one a reader gets would
    depend on the reader).

    Parameters
    ----------
    infos : list of zipfile.ZipInfo
        ``ZipFile.infolist()`` of the archive.
    size : int
        The archive's length in bytes.
    """
    names = [i.filename for i in infos]
    if len(set(names)) != len(names):
        return "duplicate members in the archive"
    for info in infos:
        if info.compress_type != zipfile.ZIP_STORED:
            return f"member {info.filename}: compressed members are not accepted"
        if info.file_size > size:
            return f"member {info.filename}: larger than the whole file"
    return None


def npy_array(raw: bytes):
    """The array of the bytes of a ``.npy`` file (a member of our archives).

    Its header is read first and its data must be exactly the size the header claims, so a
    crafted header cannot make ``np.load`` allocate more than the bytes at hand (it would
    allocate what the header says, terabytes if it says so, before finding the data short);
    arrays of Python objects, which need pickle, are refused.

    Raises
    ------
    ValueError
        Saying why the bytes are not a plain numeric array.
    """
    import io

    import numpy as np

    buf = io.BytesIO(raw)
    version = np.lib.format.read_magic(buf)
    read_header = {(1, 0): np.lib.format.read_array_header_1_0,
                   (2, 0): np.lib.format.read_array_header_2_0}.get(version)
    if read_header is None:
        raise ValueError(f".npy version {version[0]}.{version[1]} is not read")
    shape, _, dtype = read_header(buf)
    if dtype.hasobject:
        raise ValueError("an array of objects needs pickle, which is refused")
    if len(raw) - buf.tell() != dtype.itemsize * math.prod(shape):
        raise ValueError(f"its data are not the size its header claims ({shape}, {dtype})")
    return np.load(io.BytesIO(raw), allow_pickle=False)


_COUNT_WORDS = {1: "one", 2: "two", 3: "three", 4: "four", 5: "five"}


def cached_by_file(fn: Callable) -> Callable:
    """``fn(path, *args)`` (a parse of a small input file into an array) cached by the path, the
    arguments and the file's modification time, size and inode, so that an edited file is read
    again; each call returns a copy.  For files that every batch of worlds reads (the landmark
    and obstacle files)."""
    import functools

    @functools.lru_cache(maxsize=8)
    def cached(path: str, stamp, *args):
        return fn(path, *args)

    @functools.wraps(fn)
    def wrapper(path, *args):
        try:
            st = os.stat(path)
            stamp = (st.st_mtime_ns, st.st_size, st.st_ino)
        except OSError:
            stamp = None  # fn's own read reports it
        return cached(os.fspath(path), stamp, *args).copy()

    return wrapper


class NumberRow(NamedTuple):
    """One row of a number file (:func:`read_number_rows`)."""

    line: int
    """Its line number, from 1."""
    keyword: str | None
    """The row's keyword (``"wall"``), lower case; None for a plain row."""
    values: tuple[float, ...]
    """Its numbers, finite."""


_DECIMAL = re.compile(r"[+-]?(?:(?:\d+\.?\d*|\.\d+)(?:e[+-]?\d+)?|inf(?:inity)?|nan)",
                      re.ASCII | re.IGNORECASE)
"""A number of the small text formats: decimal digits with an optional point and exponent
(``inf`` and ``nan`` read too, to be refused as not finite with their own message)."""


def read_number_rows(path: str | Path, limit: int, what: str, error: type, fields: str,
                     max_rows: int, row_name: str = "rows",
                     keyed: Mapping[str, str] | None = None) -> list[NumberRow]:
    """The rows of a small text file of numbers: one row per line, the numbers separated by
    spaces or commas, ``#`` starting a comment, blank lines skipped (the obstacle and landmark
    file formats).

    Parameters
    ----------
    limit : int
        The largest file read, bytes.
    what : str
        The message's first word (``obstacles``, ``landmarks``).
    error : type
        The exception raised, with a one-line message naming the file and the line.
    fields : str
        The names of a row's numbers, space-separated (``"x y r"``): a row must hold exactly
        these, each finite.
    max_rows : int
        At most this many rows (``row_name`` in the message: ``"discs"``).
    keyed : mapping, optional
        Rows of other kinds, each starting with its keyword: keyword -> the names of its
        numbers (``{"wall": "x1 y1 x2 y2 thickness"}``).

    Returns
    -------
    list of NumberRow
        One per row, in file order.
    """
    p = Path(path)
    raw = read_input(p, limit, what, error)
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise error(f"{what}: {p}: not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    kinds = dict(keyed or {})
    rows = []
    for n, line in enumerate(text.splitlines(), start=1):
        body = line.split("#", 1)[0].replace(",", " ").split()
        if not body:
            continue
        where = f"{what}: {p} line {n}"
        key = body[0].lower() if body[0].lower() in kinds else None
        if key is not None:
            body = body[1:]
        spec = fields if key is None else kinds[key]
        names = spec.split()
        if len(body) != len(names):
            count = _COUNT_WORDS.get(len(names), str(len(names)))
            start = "" if key is None else f"{key}: "
            raise error(f"{where}: {start}expected {count} numbers {spec}, got {len(body)} "
                        f"fields")
        # Python's float() also reads "1_0" (as 10), full-width and other Unicode digits;
        # a number here is the plain decimal form only.
        if not all(_DECIMAL.fullmatch(v) for v in body):
            raise error(f"{where}: not a number in {line.strip()!r}")
        values = tuple(float(v) for v in body)
        if not all(math.isfinite(v) for v in values):
            raise error(f"{where}: values must be finite, got {line.strip()!r}")
        rows.append(NumberRow(n, key, values))
        if len(rows) > max_rows:
            raise error(f"{what}: {p}: more than {max_rows} {row_name}")
    return rows


def describe_os_error(exc: OSError) -> str:
    """A one-line description of an OS error: ``strerror`` (or the message)."""
    return exc.strerror or str(exc) or type(exc).__name__


# -- outputs against inputs ------------------------------------------------------------------------

def _real(path: str | Path) -> str:
    return os.path.realpath(os.path.abspath(os.fspath(path)))


def same_file(a: str | Path, b: str | Path) -> bool:
    """Whether ``a`` and ``b`` are the same file: the same path once links are resolved, or (when
    both exist) the same inode (hard links)."""
    if _real(a) == _real(b):
        return True
    try:
        return os.path.samefile(a, b)
    except OSError:
        return False


def inside(path: str | Path, folder: str | Path) -> bool:
    """Whether ``path`` is ``folder`` or lies inside it, links resolved."""
    p, f = _real(path), _real(folder)
    return p == f or p.startswith(f.rstrip(os.sep) + os.sep)


def check_outputs(outputs: Mapping[str, Iterable[str | Path] | str | Path | None],
                  inputs: Mapping[str, str | Path | None] = {},
                  folders: Mapping[str, str | Path | None] = {}) -> None:
    """Refuse outputs that would destroy an input or each other, before any work is done.

    Parameters
    ----------
    outputs : mapping
        Parameter name (``"json"``, ``"out"``, ...) -> the file(s) it writes (None: not set).
    inputs : mapping
        A description of each input (``"the config"``, ``"the policy"``) -> its path.
    folders : mapping
        Parameter name -> a folder that is written to or removed as a whole (a checkpoint
        folder): no input may lie inside it.

    Raises
    ------
    ArgumentError
        Naming the output's parameter: it is an input (through links too), it is an existing
        folder or something else that is not a regular file (a device, a pipe), a component of
        its path is not a folder, it ends in a slash, or two outputs are one file.
    """
    for what, given in (("outputs", outputs), ("inputs", inputs), ("folders", folders)):
        # A list of paths was an AttributeError of .items() below.
        if not isinstance(given, Mapping) or not all(isinstance(k, str) for k in given):
            raise ArgumentError(what, f"must map names to paths, got {given!r}")
    for name, v in (*inputs.items(), *folders.items()):
        if v is not None and not isinstance(v, (str, os.PathLike)):
            raise ArgumentError(name, f"must be a path, got {v!r}")
    ins = {k: Path(v) for k, v in inputs.items() if v is not None}
    seen: dict[str, tuple[str, Path]] = {}
    for param, paths in outputs.items():
        if paths is None:
            continue
        if isinstance(paths, (str, os.PathLike)):
            paths = [paths]
        for text in paths:
            if str(text).endswith(("/", os.sep)):  # Path() would drop the slash silently
                raise ArgumentError(param, f"{text} names a folder, expected a file")
            out = Path(text)
            for what, src in ins.items():
                if same_file(out, src):
                    raise ArgumentError(param, f"{out} is {what} ({src}); refusing to "
                                               f"overwrite an input")
            if out.is_dir():
                raise ArgumentError(param, f"{out} is a folder, expected a file")
            if out.exists() and not out.is_file():
                raise ArgumentError(param, f"{out} is not a regular file (a device, pipe or "
                                           f"socket), expected a file")
            if out.exists() and _is_standard_stream(out):
                raise ArgumentError(param, f"{out} is this command's own standard output or "
                                           f"error; give a file of its own")
            check_parent(out, param)
            key = _real(out)
            if key in seen and seen[key][0] != param:
                raise ArgumentError(param, f"{_braces(out)} is also the output of {{0}}; give "
                                           f"them different files", others=(seen[key][0],))
            seen[key] = (param, out)
    for param, folder in folders.items():
        if folder is None:
            continue
        for what, src in ins.items():
            if inside(src, folder):
                raise ArgumentError(param, f"{src} ({what}) lies in the folder {folder} that "
                                           f"this run writes into")


def _braces(path) -> str:
    """A path to put into an ``ArgumentError`` template (braces doubled)."""
    return str(path).replace("{", "{{").replace("}", "}}")


def _is_standard_stream(path: Path) -> bool:
    """Whether ``path`` is the file this process's stdout or stderr writes to (a report written
    there by replacing the file would lose what the command prints)."""
    try:
        st = os.stat(path)
    except OSError:
        return False
    for fd in (1, 2):
        try:
            other = os.fstat(fd)
        except OSError:
            continue
        if (st.st_dev, st.st_ino) == (other.st_dev, other.st_ino):
            return True
    return False


def check_parent(path: str | Path, param: str, shown: str | Path | None = None) -> None:
    """Refuse ``path`` when a component of its folder exists but is not a folder (the message
    names ``shown``, default ``path``)."""
    p = Path(path).absolute().parent
    while not p.exists():
        if p.parent == p:
            return
        p = p.parent
    if not p.is_dir():
        raise ArgumentError(param, f"{path if shown is None else shown}: {p} is not a folder")


# -- locks -----------------------------------------------------------------------------------------

class LockHeldError(SlampilotError):
    """Another process holds the lock."""


class ExclusiveLock:
    """An exclusive, non-blocking OS lock (``fcntl.flock``) on ``path``, created if needed.

    The lock is the kernel's: it goes with the process, so a killed run never leaves a stale
    lock behind.  The lock file is removed on release.

    Parameters
    ----------
    path : path
        The lock file.
    what : str
        What the lock guards, for the message of :class:`LockHeldError`.
    """

    def __init__(self, path: str | Path, what: str):
        self.path = Path(path)
        self.what = what
        self.fd: int | None = None

    def acquire(self) -> "ExclusiveLock":
        import fcntl

        while True:
            try:
                fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o666)
            except OSError as exc:
                raise SlampilotError(f"{self.path}: cannot create the lock file of "
                                     f"{self.what} ({describe_os_error(exc)})") from None
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                os.close(fd)
                raise LockHeldError(f"another run holds {self.what} (lock {self.path}); wait "
                                    f"for it to finish") from None
            except OSError:
                os.close(fd)
                raise
            # The holder before us may have removed the file after we opened it: then our
            # lock is on a file nobody else can find; start again.
            try:
                same = os.path.samestat(os.fstat(fd), os.stat(self.path))
            except FileNotFoundError:
                same = False
            if same:
                self.fd = fd
                return self
            os.close(fd)

    def release(self) -> None:
        if self.fd is None:
            return
        try:
            os.unlink(self.path)
        except OSError:
            pass
        os.close(self.fd)
        self.fd = None

    def __enter__(self) -> "ExclusiveLock":
        return self.acquire()

    def __exit__(self, *exc) -> None:
        self.release()
