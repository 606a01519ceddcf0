"""The numeric text tables real robot logs come in: whitespace separated, ``#`` comments.

:func:`read_table` reads one into a float array with the line number of each row, so that a
later check can name the line it refuses; every problem with the file is a
:class:`~slampilot.errors.DataError` with a one-line message that names the file (and the line,
for a malformed line).
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from ..errors import DataError
from ..fileio import NotRegularFileError, describe_os_error, open_regular

_BATCH_LINES = 1 << 14


def _count_line_breaks(f) -> int:
    """An upper bound of the lines of the binary file ``f`` (every ``\\n`` and ``\\r``, plus
    one), read in blocks; ``f`` is rewound."""
    n = 1
    while True:
        block = f.read(1 << 20)
        if not block:
            break
        n += block.count(b"\n") + block.count(b"\r")
    f.seek(0)
    return n


def read_table(path: str | Path, ncols: int, return_lines: bool = False):
    """Read a whitespace-separated numeric table with ``#`` comments.

    The file is read line by line in batches straight into the output array, so the memory a
    read takes is close to the size of the numbers it returns (not a multiple of the file's).

    Parameters
    ----------
    path : path-like
    ncols : int
        Number of columns every data line must have.

    return_lines : bool, optional
        Also return the 1-based line number of each row (for later error messages).

    Returns
    -------
    data : (rows, ncols) float64 ndarray
    lines : (rows,) int64 ndarray
        Only with ``return_lines``.

    Raises
    ------
    DataError
        If the file is missing, unreadable or not a regular file, a line has the wrong number of
        fields or a field that is not a finite number (the message names the file and the
        1-based line), or the data do not fit in memory.
    """
    path = Path(path)
    try:
        return _read_table(path, ncols, return_lines)
    except FileNotFoundError:
        raise DataError(f"{path}: file not found") from None
    except IsADirectoryError:
        raise DataError(f"{path}: is a directory, not a data file") from None
    except NotRegularFileError as exc:
        raise DataError(f"{path}: {exc.strerror}") from None
    except OSError as exc:
        raise DataError(f"{path}: cannot read ({describe_os_error(exc)})") from None
    except MemoryError:
        raise DataError(f"{path}: out of memory reading the file") from None


def _read_table(path: Path, ncols: int, return_lines: bool):
    with open_regular(path, "rb") as raw:
        cap = _count_line_breaks(raw)
        data = np.empty((cap, ncols))
        line_no = np.empty(cap, dtype=np.int64)
        rows = 0
        tokens: list[str] = []
        nos: list[int] = []

        def flush() -> None:
            nonlocal rows
            if not nos:
                return
            k = len(nos)
            # float() and NumPy read "1_0" as 10 and full-width or other Unicode digits as
            # numbers; a data file's numbers are plain ASCII decimals (one string test per
            # batch, not one per field).
            joined = "".join(tokens)
            ok = joined.isascii() and "_" not in joined
            if ok:
                try:
                    block = np.array(tokens, dtype=np.float64).reshape(k, ncols)
                    ok = bool(np.isfinite(block).all())
                except ValueError:
                    ok = False
            if not ok:
                _first_bad_field(path, tokens, nos, ncols)
            data[rows:rows + k] = block
            line_no[rows:rows + k] = nos
            rows += k
            tokens.clear()
            nos.clear()

        # utf-8-sig: a byte-order mark (as some editors save) is not part of the first field.
        text = io.TextIOWrapper(raw, encoding="utf-8-sig", errors="replace", newline=None)
        # A Python split per line is ~10x faster than np.loadtxt here and keeps the line
        # numbers that an error message needs.
        for no, line in enumerate(text, start=1):
            hash_at = line.find("#")
            if hash_at >= 0:
                line = line[:hash_at]
            parts = line.split()
            if not parts:
                continue
            if len(parts) != ncols:
                raise DataError(f"{path}: line {no}: expected {ncols} fields, found {len(parts)}")
            tokens.extend(parts)
            nos.append(no)
            if len(nos) >= _BATCH_LINES:
                flush()
        flush()
    # Shrink in place: no second copy of the data.
    data.resize((rows, ncols), refcheck=False)
    line_no.resize(rows, refcheck=False)
    return (data, line_no) if return_lines else data


def _first_bad_field(path: Path, tokens: list[str], nos: list[int], ncols: int) -> None:
    """Raise the DataError for the first field of a batch that is not a finite number."""
    for row, no in enumerate(nos):
        for col in range(ncols):
            tok = tokens[row * ncols + col]
            try:
                val = float(tok) if tok.isascii() and "_" not in tok else np.nan
            except ValueError:
                val = np.nan
            if not np.isfinite(val):
                raise DataError(f"{path}: line {no}: field {col + 1} is not a finite "
                                f"number: {tok[:40]!r}")
    raise DataError(f"{path}: malformed numbers")  # pragma: no cover - unreachable


def integer_column(data: np.ndarray, lines: np.ndarray, col: int, path: Path) -> np.ndarray:
    """Column ``col`` of a table read by :func:`read_table` as int64; a field that is not an
    integer raises :class:`~slampilot.errors.DataError` naming the file and line."""
    vals = data[:, col]
    # No cast of a value an int64 cannot hold (that would warn, then fail the comparison).
    bad = np.nonzero((np.abs(vals) > 2.0**53) | (vals != np.round(vals)))[0]
    if len(bad):
        raise DataError(f"{path}: line {lines[bad[0]]}: field {col + 1} must be an integer, "
                        f"found {float(vals[bad[0]])!r}")
    return vals.astype(np.int64)
