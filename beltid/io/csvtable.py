"""Low-level CSV reading with validation that names the file, column and line (docs/data.md, header).

Comment lines (starting with ``#``) and blank lines are skipped, but line numbers in error messages
are those of the file as a user sees it in an editor. ``-`` reads standard input.
"""

from __future__ import annotations

import hashlib
import io
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from beltid.errors import InputError


@dataclass
class RawTable:
    """A parsed CSV: string columns plus the file line number of every data row."""

    source: str
    frame: pd.DataFrame  # all columns as str
    lines: np.ndarray  # 1-based file line number of each data row
    sha256: str

    @property
    def columns(self):
        return list(self.frame.columns)

    @property
    def provenance(self) -> dict:
        return {"path": self.source, "sha256": self.sha256, "rows": int(len(self.frame))}

    def has(self, column: str) -> bool:
        return column in self.frame.columns

    def numeric(self, column: str, *, finite: bool = True, integer: bool = False) -> np.ndarray:
        """Column ``column`` as float (or int) array; non-numeric or NaN values are an InputError."""
        if column not in self.frame.columns:
            raise InputError(
                f"required column is missing (columns present: {', '.join(self.columns) or 'none'})",
                path=self.source, column=column)
        raw = self.frame[column].str.strip()
        values = pd.to_numeric(raw, errors="coerce").to_numpy(dtype=float)
        bad = ~np.isfinite(values) if finite else np.isnan(values) & ~raw.str.lower().isin(["nan"])
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            what = raw.iloc[i]
            kind = "is empty" if what == "" else (
                "is not finite" if np.isnan(values[i]) or np.isinf(values[i]) else "is invalid")
            if what != "" and np.isnan(values[i]) and what.lower() not in ("nan", "-nan", "+nan"):
                kind = "is not a number"
            raise InputError(f"value '{what}' {kind}", path=self.source, column=column,
                             row=int(self.lines[i]))
        if integer:
            big = np.abs(values) > 2.0**53
            if big.any():
                i = int(np.flatnonzero(big)[0])
                raise InputError(f"value '{raw.iloc[i]}' is too large for an integer", path=self.source,
                                 column=column, row=int(self.lines[i]))
            if np.any(values != np.round(values)):
                i = int(np.flatnonzero(values != np.round(values))[0])
                raise InputError(f"value '{raw.iloc[i]}' is not an integer", path=self.source,
                                 column=column, row=int(self.lines[i]))
            return values.astype(int)
        return values

    def text(self, column: str) -> np.ndarray | None:
        """Column ``column`` as stripped strings, or None if absent."""
        if column not in self.frame.columns:
            return None
        return self.frame[column].str.strip().to_numpy(dtype=object)


def read_bytes(path) -> tuple[bytes, str]:
    """Bytes of ``path`` (``'-'`` = standard input) and the display name of the source."""
    if isinstance(path, pd.DataFrame):  # the Python API: a table in memory, CSV columns as named
        return path.to_csv(index=False).encode(), "<DataFrame>"
    if str(path) == "-":
        data = sys.stdin.buffer.read() if hasattr(sys.stdin, "buffer") else sys.stdin.read().encode()
        return data, "-"
    p = Path(path)
    if not p.exists():
        raise InputError("file does not exist", path=p)
    if p.is_dir():
        raise InputError("is a directory, expected a file", path=p)
    try:
        return p.read_bytes(), str(path)
    except OSError as exc:
        raise InputError(f"cannot be read ({exc.strerror})", path=p) from exc


def read_csv(path, *, data: bytes | None = None, source: str | None = None) -> RawTable:
    """Parse a beltid CSV into a :class:`RawTable` (strings), checking it is not empty.

    ``data`` may carry the bytes already read (e.g. from stdin) to avoid reading twice.
    """
    if data is None:
        data, source = read_bytes(path)
    source = source if source is not None else str(path)
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise InputError(f"is not UTF-8 text (byte {exc.start})", path=source) from exc
    kept, lines = [], []
    for n, line in enumerate(text.splitlines(), start=1):
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        kept.append(line)
        lines.append(n)
    if not kept:
        raise InputError("is empty (no header row)", path=source)
    if len(kept) == 1:
        raise InputError("has a header but no data rows", path=source)
    header = [h.strip() for h in kept[0].split(",")]
    if len(set(header)) != len(header):
        dup = next(h for h in header if header.count(h) > 1)
        raise InputError("header repeats a column name", path=source, column=dup, row=lines[0])
    if any(h == "" for h in header):
        raise InputError("header has an empty column name", path=source, row=lines[0])
    for ln, row in zip(lines[1:], kept[1:]):
        if row.count(",") != len(header) - 1:
            raise InputError(f"has {row.count(',') + 1} fields, the header has {len(header)}",
                             path=source, row=ln)
    frame = pd.read_csv(io.StringIO("\n".join(kept)), dtype=str, keep_default_na=False,
                        skipinitialspace=True)
    frame.columns = header
    return RawTable(source, frame, np.asarray(lines[1:]), hashlib.sha256(data).hexdigest())


def check_increasing(values: np.ndarray, table: RawTable, column: str, rows=None):
    """Raise InputError at the first row where ``values`` does not strictly increase."""
    d = np.diff(values)
    if np.any(d <= 0):
        i = int(np.flatnonzero(d <= 0)[0]) + 1
        lines = table.lines if rows is None else table.lines[rows]
        raise InputError(f"does not strictly increase ({values[i - 1]:g} then {values[i]:g})",
                         path=table.source, column=column, row=int(lines[i]))


def check_magnitude(values: np.ndarray, table: RawTable, column: str, limit: float, unit: str = ""):
    """Raise InputError at the first row where ``|value| > limit``: a value beyond the physically
    meaningful range of its quantity (1e300 is no frequency; a unit or export error), named with
    its row before any arithmetic can overflow on it."""
    bad = ~(np.abs(values) <= limit)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        u = f" {unit}" if unit else ""
        raise InputError(f"value {values[i]:g} is outside the physically meaningful range "
                         f"(|value| <= {limit:g}{u})", path=table.source, column=column,
                         row=int(table.lines[i]))

