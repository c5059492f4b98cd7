"""Results of a batch run in one folder: a journal written as each case finishes, the Parquet and CSV tables,
summary.json, plots.

`rows.jsonl` is the journal: one JSON line per finished case, flushed and synced as the case
finishes, so Ctrl-C, a crashed worker or a killed driver keep every row that was done; a line
torn by a crash is dropped when the folder is opened again. `results.parquet` and
`results.csv` are the same rows as a table (one per case hash, the latest row winning), written
from the journal every few seconds and at the end. Re-running a sweep on the folder skips the
hashes already there. No Ray here: the tables and plots are plain pyarrow and matplotlib.
"""
from __future__ import annotations

import json
import math
import os
import re
import time
from collections import Counter
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

from fpr_sim.loop import report
from fpr_sim.batch.sweep import STATUSES, worst_case

JOURNAL = "rows.jsonl"
TABLE = "results"        # results.parquet, results.csv
SUMMARY = "summary.json"


class ResultStore:
    """The journal of a results folder, opened for appending (a torn last line is cut off first)."""

    def __init__(self, folder: str | Path) -> None:
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        self.journal = self.folder / JOURNAL
        self.rows: list[dict] = []
        self.torn = 0
        if self.journal.exists():
            self._read()
        self._written = time.monotonic()

    def reload(self) -> None:
        """The rows as the journal on disk holds them: a Ctrl-C between a row's write and its entry in `rows`
        leaves the list one short of the journal, the record that a resumed sweep trusts."""
        self.rows, self.torn = [], 0
        if self.journal.exists():
            self._read()

    def _read(self) -> None:
        data = self.journal.read_bytes()
        complete = data[:data.rfind(b"\n") + 1]
        for line in complete.splitlines():
            try:
                self.rows.append(json.loads(line))
            except json.JSONDecodeError:
                self.torn += 1
        if len(complete) < len(data):   # a line cut by a crash: keep the journal appendable
            self.torn += 1
            with open(self.journal, "r+b") as handle:
                handle.truncate(len(complete))

    def done(self, redo: Iterable[str] = ()) -> set[str]:
        """Hashes of the cases already in the folder, but those whose latest row has a status in `redo`."""
        redo = set(redo)
        return {row["case_hash"] for row in self.latest() if row.get("status") not in redo}

    def append(self, row: Mapping[str, Any]) -> None:
        with open(self.journal, "a", encoding="utf-8") as handle:
            handle.write(json.dumps(row, allow_nan=True) + "\n")
            handle.flush()
            os.fsync(handle.fileno())
        self.rows.append(dict(row))

    def latest(self) -> list[dict]:
        """One row per case hash, the latest, in the order of case_index (then of the journal)."""
        by_hash = {row["case_hash"]: row for row in self.rows}
        return sorted(by_hash.values(), key=lambda row: (row.get("case_index", math.inf)))

    def write_tables(self, every_s: float = 0.0) -> list[Path]:
        """results.parquet and results.csv from the journal; with every_s, only if that long since the last."""
        if every_s and time.monotonic() - self._written < every_s:
            return []
        self._written = time.monotonic()
        return write_table(self.latest(), self.folder / TABLE)


def write_table(rows: Sequence[Mapping[str, Any]], stem: Path) -> list[Path]:
    """`stem`.parquet and `stem`.csv of `rows` (columns: the union, in first-seen order); written atomically."""
    import pyarrow as pa
    import pyarrow.csv as pa_csv
    import pyarrow.parquet as pq

    columns: dict[str, None] = {}
    for row in rows:
        columns.update(dict.fromkeys(row))
    arrays = {}
    for column in columns:
        values = [row.get(column) for row in rows]
        try:
            arrays[column] = pa.array(values)
        except (pa.ArrowInvalid, pa.ArrowTypeError):  # mixed types (a refused case's bad value): as text
            arrays[column] = pa.array([None if v is None else json.dumps(v) for v in values], pa.string())
    table = pa.table(arrays) if arrays else pa.table({"case_hash": pa.array([], pa.string())})
    paths = [stem.with_suffix(".parquet"), stem.with_suffix(".csv")]
    for path, write in zip(paths, (pq.write_table, pa_csv.write_csv)):
        partial = path.with_name(path.name + ".partial")
        write(table, partial)
        os.replace(partial, path)
    return paths


def read_table(path: str | Path) -> list[dict]:
    """The rows of a results.parquet, as dicts."""
    import pyarrow.parquet as pq

    return pq.read_table(path).to_pylist()


def configuration_key(row: Mapping[str, Any]) -> str:
    """What one configuration shares over its missions and seeds: labels and swept values (controller, plant)."""
    return json.dumps({k: v for k, v in row.items()
                       if k.startswith(("controller.", "plant.")) or k in ("controller_label", "plant_label")},
                      sort_keys=True)


def summarise(rows: Sequence[Mapping[str, Any]], **extra: Any) -> dict:
    """summary.json of a batch: counts per status, the objective (sweep.objective) per case and per configuration
    (its worst case over missions and seeds, sweep.worst_case), the best, and `extra` (e.g. code versions)."""
    statuses = Counter(row.get("status") for row in rows)
    by_configuration: dict[str, list] = {}
    for row in rows:
        by_configuration.setdefault(configuration_key(row), []).append(row)
    configurations = sorted(({"configuration": json.loads(key), "cases": len(members),
                              "worst_case_objective": worst_case(members),
                              "failed": sum(m.get("status") != "finished" for m in members)}
                             for key, members in by_configuration.items()),
                            key=lambda c: c["worst_case_objective"])
    finished = [row for row in rows if row.get("status") == "finished"]
    best = min(finished, key=lambda row: row["objective"], default=None)
    return {"cases": len(rows), "statuses": {status: statuses.get(status, 0) for status in STATUSES},
            "within_paper_bounds": sum(row.get("objective", math.inf) < 1.0 for row in rows),
            "objective": "worst mean |error| / the paper's bound over the 18 coordinates (passive "
                         f"{report.PASSIVE_BOUND:g}, drone angles {report.ATTITUDE_BOUND:g}); inf: saturated or "
                         "not finished",
            "best_case": None if best is None else {"case_hash": best["case_hash"], "objective": best["objective"]},
            "configurations": configurations,
            "failures": [{"case_hash": row["case_hash"], "status": row.get("status"), "reason": row.get("reason")}
                         for row in rows if row.get("status") != "finished"],
            "code_versions": sorted({row["code_version"] for row in rows if row.get("code_version")}),
            "kernels_compiled_in_workers": sum(row.get("kernels_compiled") or 0 for row in rows),
            **extra}


def write_summary(summary: Mapping[str, Any], folder: Path) -> Path:
    path = Path(folder) / SUMMARY
    partial = path.with_name(path.name + ".partial")
    partial.write_text(json.dumps(summary, indent=2, allow_nan=True) + "\n")
    os.replace(partial, path)
    return path


def swept_columns(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    """Columns naming a case that take more than one value over the rows (the swept parameters)."""
    columns: dict[str, None] = {}
    for row in rows:
        columns.update(dict.fromkeys(k for k in row if k.startswith(("controller.", "plant."))
                                     or k in ("mission", "controller_label", "plant_label")))
    return [c for c in columns if len({json.dumps(row.get(c)) for row in rows}) > 1]


def plot(rows: Sequence[Mapping[str, Any]], folder: Path) -> list[Path]:
    """One PNG per swept parameter (by seed if none): the worst passive and drone-angle mean |error| of each case
    against it, log scale, the paper's bounds drawn, cases that did not finish marked above the rest."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not rows:
        return []
    paths = []
    for column in swept_columns(rows) or ["seed"]:
        values = [row.get(column) for row in rows]
        numeric = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)
        categories = sorted({json.dumps(v) for v in values})
        x = values if numeric else [categories.index(json.dumps(v)) for v in values]
        figure, axes = plt.subplots(1, 2, figsize=(12, 4.5))
        for ax, (key, bound, title) in zip(axes, (("worst_passive_mean", report.PASSIVE_BOUND, "passive coordinates"),
                                                  ("worst_attitude_mean", report.ATTITUDE_BOUND, "drone angles"))):
            ok = [(xi, row[key]) for xi, row in zip(x, rows)
                  if row.get("status") == "finished" and row.get(key, 0) > 0]
            failed = [xi for xi, row in zip(x, rows) if row.get("status") != "finished"]
            if ok:
                ax.scatter(*zip(*ok), s=18, label="finished")
            top = 10 * max([bound] + [y for _, y in ok])
            if failed:
                ax.scatter(failed, [top] * len(failed), marker="x", color="red", label="diverged / refused / crashed")
            ax.axhline(bound, color="k", linestyle="--", linewidth=1, label=f"paper's bound {bound:g}")
            ax.set_yscale("log")
            ax.set_xlabel(column)
            ax.set_ylabel("worst mean |error| (m or rad)")
            ax.set_title(title)
            if not numeric:
                ax.set_xticks(range(len(categories)), [c.strip('"') for c in categories], rotation=20)
            ax.legend(fontsize=8)
        figure.suptitle(f"sweep: error against {column} ({len(rows)} cases)")
        figure.tight_layout()
        path = Path(folder) / f"error_vs_{re.sub(r'[^A-Za-z0-9_.-]+', '_', column)}.png"
        figure.savefig(path, dpi=110)
        plt.close(figure)
        paths.append(path)
    return paths
