"""Append-only JSON-lines results store (one object per finished run).

Each record is written with a single ``write`` of one complete line, flushed and fsynced
before the next run is reported, so that a sweep killed at any moment (SIGKILL included)
loses only the runs that had not finished. A torn last line — possible only if the
machine dies inside that one write — is ignored on reading and cut off before the next
append, so it never breaks a later read. Reports and figures are written to a temporary
file and renamed over the old one (atomic on POSIX), never left half-written.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import pandas as pd

RESULTS = "results.jsonl"
RECORD_FIELDS = ("formulation", "formulation_hash", "formulation_path", "planner", "kind",
                 "options", "seed", "duration_s", "statuses", "key")


def _clean(obj: Any) -> Any:
    """JSON has no NaN/inf: map them to None."""
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_clean(v) for v in obj]
    return obj


def run_key(record: dict[str, Any]) -> str:
    """What identifies a run for ``--resume``: formulation content, planner and its
    options, seed and duration."""
    ident = {k: record.get(k) for k in ("formulation_hash", "planner", "kind", "options", "seed",
                                        "duration_s")}
    return hashlib.sha256(json.dumps(ident, sort_keys=True).encode()).hexdigest()[:20]


def _repair_tail(path: Path) -> None:
    """Cut a torn final line (no trailing newline) so that appends start clean."""
    if not path.exists() or path.stat().st_size == 0:
        return
    with path.open("rb+") as fh:
        fh.seek(-1, os.SEEK_END)
        if fh.read(1) == b"\n":
            return
        fh.seek(0)
        data = fh.read()
        fh.truncate(data.rfind(b"\n") + 1)


class ResultsWriter:
    """Appends run records to ``DIR/results.jsonl`` durably, one line per run.

    A run whose key (:func:`run_key`, the one ``--resume`` uses) is already in the file is
    not appended again: re-running into the same ``--out`` never duplicates a line.
    """

    def __init__(self, out_dir: str | Path) -> None:
        self.dir = Path(out_dir)
        self.dir.mkdir(parents=True, exist_ok=True)
        self.path = self.dir / RESULTS
        _repair_tail(self.path)
        self.keys = done_keys(self.path)

    def append(self, record: dict[str, Any]) -> bool:
        """Write ``record``; False (and nothing written) when its run is already there."""
        rec = dict(record)
        rec.setdefault("key", run_key(rec))
        if rec["key"] in self.keys:
            return False
        line = (json.dumps(_clean(rec), sort_keys=True, allow_nan=False) + "\n").encode()
        fd = os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
        try:
            os.write(fd, line)
            os.fsync(fd)
        finally:
            os.close(fd)
        self.keys.add(rec["key"])
        return True


def iter_records(path: str | Path) -> Iterator[dict[str, Any]]:
    """Records of a results file (or of ``DIR/results.jsonl``); torn lines skipped."""
    p = Path(path)
    if p.is_dir():
        p = p / RESULTS
    if not p.exists():
        return
    with p.open("rb") as fh:
        for raw in fh:
            if not raw.endswith(b"\n"):
                break  # torn tail of a killed writer
            try:
                rec = json.loads(raw)
            except (json.JSONDecodeError, UnicodeDecodeError):
                continue
            if isinstance(rec, dict):
                yield rec


def done_keys(path: str | Path) -> set[str]:
    """Keys of the runs already recorded (for ``--resume``)."""
    return {r.get("key") or run_key(r) for r in iter_records(path)}


def load(path: str | Path) -> pd.DataFrame:
    """The runs of a results directory (or file) as a pandas DataFrame, one row per run
    in file order: the record's fields (``formulation``, ``planner``, ``seed``,
    ``duration_s``, ``formulation_hash``, ``key``, …) and every metric as its own column
    (``visibility_ratio``, ``score``, …; see docs/conventions.md for units and
    directions). An empty file gives an empty frame with those record columns; a path that
    does not exist (or a directory without ``results.jsonl``) raises FileNotFoundError.
    """
    import pandas as pd

    p = Path(path)
    if not (p / RESULTS if p.is_dir() else p).exists():
        what = f"{p} holds no {RESULTS}" if p.is_dir() else f"{p}: no such results file or " \
                                                              "directory"
        raise FileNotFoundError(f"mpctrack.results.load: {what}")
    rows = []
    for r in iter_records(path):
        row = {k: v for k, v in r.items() if k != "metrics"}
        for k, v in (r.get("metrics") or {}).items():
            if k not in row:
                row[k] = v
            elif row[k] != v:  # a metric named like a field (duration_s) that differs
                row[f"metric_{k}"] = v
        rows.append(row)
    if not rows:
        return pd.DataFrame(columns=list(RECORD_FIELDS))
    return pd.DataFrame(rows)


def write_atomic(path: str | Path, data: str | bytes) -> None:
    """Write a whole file via a temporary sibling and an atomic rename."""
    p = Path(path)
    tmp = p.with_name(f".{p.name}.tmp-{os.getpid()}")
    mode = "wb" if isinstance(data, bytes) else "w"
    with open(tmp, mode) as fh:
        fh.write(data)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, p)


def group(records: Iterable[dict[str, Any]], *keys: str) -> dict[tuple, list[dict[str, Any]]]:
    """Records grouped by the given top-level keys."""
    out: dict[tuple, list[dict[str, Any]]] = {}
    for r in records:
        out.setdefault(tuple(r.get(k) for k in keys), []).append(r)
    return out


SAFE_CHARS = frozenset("ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789._-")


def safe_name(text: str) -> str:
    """A file-name component from any text: no separators, no traversal."""
    out = "".join(c if c in SAFE_CHARS else "_" for c in str(text)).strip(".")
    return out or "_"


LOG_FIELDS = ("t", "uav", "target", "visible", "team_visible", "bank_cmd", "clearance",
              "seen_xy", "decision_t", "decision_ms", "decision_iter", "decision_cost")
# arrays a run has only with detections, an estimator, wind or occluders (``None`` otherwise)
OPTIONAL_LOG_FIELDS = ("detected", "est_xy", "wind", "obstacle_clearance")


def log_path(out_dir: str | Path, formulation: str, planner: str, seed: int) -> Path:
    return Path(out_dir) / "logs" / f"{safe_name(formulation)}--{safe_name(planner)}--" \
                                    f"seed{int(seed)}.npz"


def save_log(result: Any, out_dir: str | Path) -> Path:
    """Store a run's log arrays (numpy ``.npz``, no pickle) for ``mpctrack plot``."""
    import io

    import numpy as np

    path = log_path(out_dir, result.formulation.name, result.planner.name, result.seed)
    path.parent.mkdir(parents=True, exist_ok=True)
    meta = json.dumps(_clean(result.record()), sort_keys=True)
    arrays = {k: getattr(result.log, k) for k in LOG_FIELDS}
    arrays.update({k: v for k in OPTIONAL_LOG_FIELDS
                   if (v := getattr(result.log, k, None)) is not None})
    buf = io.BytesIO()
    np.savez_compressed(buf, meta=np.array(meta), **arrays)
    write_atomic(path, buf.getvalue())
    return path


class StoredRun:
    """A run read back from :func:`save_log` (same attributes the plots use)."""

    def __init__(self, path: str | Path) -> None:
        import zipfile

        import numpy as np

        from mpctrack.problem.config import FormulationError
        from mpctrack.problem.schema import PlannerSpec
        from mpctrack.sim.build import load_formulation
        from mpctrack.sim.loop import Log

        # a log is input like a formulation (results directories travel): data only
        # (no pickle), and a malformed one is a FormulationError naming the file
        try:
            with np.load(path, allow_pickle=False) as data:
                self.record = json.loads(str(data["meta"]))
                self.log = Log(**{k: data[k] for k in LOG_FIELDS},
                               **{k: data[k] for k in OPTIONAL_LOG_FIELDS if k in data})
            path_of = self.record["formulation_path"]
            self.planner = PlannerSpec(str(self.record["planner"]), str(self.record["kind"]),
                                       None)
            self.seed = int(self.record["seed"])
            self.metrics = dict(self.record["metrics"])
        except (OSError, ValueError, KeyError, TypeError, EOFError, zipfile.BadZipFile) as err:
            why = " ".join(str(err).split())[:120]
            raise FormulationError(str(path), "<log>", "not a readable mpctrack log "
                                   f"({type(err).__name__}: {why})") from None
        self.formulation = load_formulation(path_of)
        # the formulation file may have changed since the run: the plot then says so
        self.stale = self.formulation.content_hash != self.record.get("formulation_hash")
