"""Results of a sweep in ``DIR/results.parquet`` (pyarrow), written as runs finish, resumable.

How a killed sweep keeps every finished row:

- each finished chunk is written at once as a small Parquet file in ``DIR/.results-parts/``
  (to a temporary name, then renamed: a part is whole or absent, even after ``kill -9``);
- every ``MERGE_EVERY_S`` seconds, and at the end or on Ctrl-C, the rows so far are merged
  into ``DIR/results.parquet`` (again a temporary file renamed into place) and the merged
  parts are deleted. Between merges the newest rows are in the parts only;
- reading a folder (a rerun, ``--plot``, :func:`read_results`) merges ``results.parquet`` and
  the parts, one row per run (``run``), sorted by run.

Every file's schema metadata holds the sweep: ``pidac.version``, ``pidac.sweep_id`` (a hash
of the sweep file's content, the base scenario and the run layout), ``pidac.sweep`` (JSON:
name, the validated file, layout, column stems), ``pidac.sweep_toml`` (the file as written)
and ``pidac.base_scenario`` (JSON). A rerun into the same folder continues only if the id and
the version agree; otherwise it stops with a one-line error, before running anything.
"""
from __future__ import annotations

import contextlib
import fcntl
import json
import os
import time
import uuid
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from .spec import SweepError
from .worker import TAIL

__all__ = ["PARTS", "RESULTS", "Store", "read_results"]

RESULTS = "results.parquet"
PARTS = ".results-parts"
LOCK = ".sweep.lock"
MERGE_EVERY_S = 2.0


_TYPES = {"run": pa.int64(), "seed": pa.int64(), "diverged": pa.bool_(), "status": pa.string(),
          "error": pa.string(), "faults": pa.string(), "wall_s": pa.float64()}


def _table(rows: list[dict]) -> pa.Table:
    """Rows (dicts, keys may differ between rows) as one table; a missing key is a null."""
    names: dict = {}
    for r in rows:
        names.update(dict.fromkeys(r))
    return pa.table({n: [r.get(n) for r in rows] for n in names})


def _rank(name: str, stems: list[str]) -> tuple[int, int]:
    """Sort key of a column: (its stem's place, the joint number of ``stem_j``, 0 for ``stem``)."""
    for i, st in enumerate(stems):
        if name == st:
            return i, 0
        tail = name[len(st) + 1:]
        if name.startswith(st + "_") and tail.isdigit():
            return i, int(tail)
    return len(stems), 0


def _tidy(table: pa.Table, meta: dict) -> pa.Table:
    """One row per run, sorted by run; columns in the sweep's order (run, swept keys, seed,
    metrics, then diverged, status, error, faults, wall_s); a kept metric that no row has yet
    is a null column; the sweep in the schema metadata."""
    _, first = np.unique(table["run"].to_numpy(), return_index=True)
    table = table.take(pa.array(first))
    info = json.loads(meta["pidac.sweep"])
    stems = ["run", *info["stems"], *info["metrics"], *TAIL]
    have = {_rank(n, stems)[0] for n in table.column_names}
    for m in info["metrics"]:
        if _rank(m, stems)[0] not in have:
            table = table.append_column(m, pa.nulls(len(table)))
    for name, typ in _TYPES.items():            # fixed types, whatever the rows so far hold
        if name in table.column_names and table[name].type != typ:
            table = table.set_column(table.column_names.index(name), name, table[name].cast(typ))
    names = sorted(table.column_names, key=lambda n: _rank(n, stems))
    return table.select(names).replace_schema_metadata(meta)


def _meta_of(path: Path) -> dict:
    md = pq.read_schema(path).metadata or {}
    return {k.decode(): v.decode() for k, v in md.items()}


def _check_meta(old: dict, new: dict | None, where: Path) -> None:
    """A folder's results may be continued only by the same sweep and pidac version."""
    if "pidac.sweep_id" not in old:
        raise SweepError(f"--out {where.parent}: {where.name} is not from pidac sweep; use another folder")
    if new is None:
        return
    if old.get("pidac.version") != new["pidac.version"]:
        raise SweepError(f"--out {where.parent}: written by pidac {old.get('pidac.version')}, this is "
                         f"pidac {new['pidac.version']}; use a new folder to rerun")
    if old["pidac.sweep_id"] != new["pidac.sweep_id"]:
        name = json.loads(old.get("pidac.sweep", "{}")).get("name", "?")
        raise SweepError(f"--out {where.parent}: holds the results of another sweep ({name!r}, or this "
                         "one since changed); use a new folder or delete it")


def _load(out: Path, meta: dict | None) -> tuple[list[pa.Table], list[Path], dict | None]:
    """Tables and part files already in ``out`` (checked against ``meta`` when given)."""
    tables, parts, found = [], [], None
    res = out / RESULTS
    files = [res] if res.is_file() else []
    pdir = out / PARTS
    if pdir.is_dir():
        for f in pdir.iterdir():
            if f.name.endswith(".tmp"):
                continue
            files.append(f)
            parts.append(f)
    for f in files:
        try:
            m = _meta_of(f)
            _check_meta(m, meta, res)
            tables.append(pq.read_table(f))
        except (pa.ArrowInvalid, OSError) as e:
            raise SweepError(f"--out {out}: cannot read {f.name}: {str(e).splitlines()[0]}") from None
        found = found or m
    return tables, parts, found


def read_results(out: str | Path) -> tuple[pa.Table, dict]:
    """The rows in a sweep folder (``results.parquet`` and unmerged parts) and its metadata."""
    out = Path(out)
    if not out.is_dir():
        raise SweepError(f"{out}: no such folder")
    tables, _, meta = _load(out, None)
    if meta is None:
        raise SweepError(f"{out}: no {RESULTS} (not a pidac sweep folder)")
    return _tidy(pa.concat_tables(tables, promote_options="permissive"), meta), meta


class Store:
    """The results of one sweep in ``out``: :meth:`done` runs, :meth:`append` a chunk's rows,
    :meth:`merge` into ``results.parquet``. Holds an exclusive lock on the folder while open."""

    def __init__(self, out: str | Path, meta: dict):
        self.out, self.meta = Path(out), meta
        self._tables: list[pa.Table] = []
        self._parts: list[Path] = []
        self._last_merge = time.monotonic()
        self._lock: int | None = None
        self._dirty = False

    def existing(self) -> set[int]:
        """Runs already in the folder (checks it holds this sweep); reads only, writes nothing."""
        if not self.out.is_dir():
            return set()
        self._tables, self._parts, _ = _load(self.out, self.meta)
        self._dirty = bool(self._parts)
        return {int(r) for t in self._tables for r in t["run"].to_numpy()}

    def open(self) -> Store:
        """Create the folder and take its lock (one sweep at a time per folder)."""
        (self.out / PARTS).mkdir(parents=True, exist_ok=True)
        for f in (self.out / PARTS).glob("*.tmp"):
            f.unlink(missing_ok=True)
        fd = os.open(self.out / LOCK, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise SweepError(f"--out {self.out}: another pidac sweep is writing there") from None
        self._lock = fd
        return self

    def _write(self, table: pa.Table, path: Path) -> None:
        tmp = path.with_name(path.name + f".{uuid.uuid4().hex[:8]}.tmp")
        try:
            pq.write_table(table.replace_schema_metadata(self.meta), tmp)
            os.replace(tmp, path)
        finally:
            with contextlib.suppress(FileNotFoundError):
                tmp.unlink()

    def append(self, rows: list[dict]) -> None:
        """Write one chunk's rows now (a part file); merge if the last merge is old enough."""
        if not rows:
            return
        t = _table(rows)
        p = self.out / PARTS / f"part-{rows[0]['run']:09d}-{uuid.uuid4().hex[:8]}.parquet"
        self._write(t, p)
        self._tables.append(t)
        self._parts.append(p)
        self._dirty = True
        if time.monotonic() - self._last_merge >= MERGE_EVERY_S:
            self.merge()

    def merge(self) -> pa.Table | None:
        """Every row so far into ``results.parquet``; the merged parts are then deleted."""
        if not self._tables:
            return None
        table = _tidy(pa.concat_tables(self._tables, promote_options="permissive"), self.meta)
        if self._dirty or not (self.out / RESULTS).is_file():
            self._write(table, self.out / RESULTS)
        for p in self._parts:
            p.unlink(missing_ok=True)
        self._tables, self._parts, self._dirty = [table], [], False
        self._last_merge = time.monotonic()
        return table

    def close(self) -> None:
        """Merge what is left, remove the empty parts folder, release the lock."""
        try:
            self.merge()
            with contextlib.suppress(OSError):
                (self.out / PARTS).rmdir()
        finally:
            if self._lock is not None:
                with contextlib.suppress(OSError):
                    (self.out / LOCK).unlink()
                os.close(self._lock)
                self._lock = None
