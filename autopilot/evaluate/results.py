"""A campaign's results folder: one row per run, kept so that nothing finished is lost.

``DIR/campaign.json``   the campaign's identity and hash (results of one campaign only), and
                        the campaign file's path as given (``file``; not part of the
                        identity: the report's re-fly commands name it);
``DIR/rows.jsonl``      the row log: one JSON line per finished run, appended and flushed to
                        disk as each run ends (Ctrl-C or a kill loses no finished row; a line
                        torn by a kill mid-write is cut off when the folder is opened again);
``DIR/results.parquet`` and ``DIR/results.csv``: the table, rows sorted by run id, rebuilt
                        from the row log at the end of each command (written to a temporary
                        file and renamed, so a reader never sees half a table).  Its columns
                        are every row's: a folder resumed by a newer version, whose rows carry
                        metrics the older rows lack, keeps them, empty (null) in the older rows.

Floats go through JSON as Python's shortest repr, which reads back bit-identical; nan and inf
as JSON's NaN and Infinity (Python's json extension).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

from autopilot.evaluate.campaign import Campaign
from rovcore import UserError

CAMPAIGN_FILE = "campaign.json"
ROW_LOG = "rows.jsonl"
PARQUET = "results.parquet"
CSV = "results.csv"


class ResultsDir:
    """The results folder of one campaign; :meth:`open` checks it belongs to it.

    Parameters
    ----------
    path : path
    campaign : Campaign
    """

    def __init__(self, path: str | Path, campaign: Campaign) -> None:
        self.path = Path(path)
        self.campaign = campaign

    def check(self) -> None:
        """Refuse a folder that holds something other than this campaign's results.

        Raises
        ------
        UserError
            A folder of another campaign (its hash differs), or a non-empty folder that is
            no results folder; nothing is touched.
        """
        p = self.path
        if p.exists() and not p.is_dir():
            raise UserError(f"{p} is a file, not a results folder")
        if not p.exists() or not any(p.iterdir()):
            return
        meta = p / CAMPAIGN_FILE
        if not meta.exists():
            raise UserError(f"{p} is not empty and holds no {CAMPAIGN_FILE}: not a results "
                            "folder; choose another -o DIR")
        try:
            theirs = json.loads(meta.read_text()).get("hash")
        except (OSError, ValueError, AttributeError):
            theirs = None
        if theirs != self.campaign.hash:
            raise UserError(f"{p} holds the results of another campaign (hash {theirs}, this "
                            f"one {self.campaign.hash}): choose another -o DIR")

    def open(self) -> dict[int, dict]:
        """Check, create if new, and return the rows finished so far by run id."""
        self.check()
        self.path.mkdir(parents=True, exist_ok=True)
        meta = self.path / CAMPAIGN_FILE
        if not meta.exists():
            _write_atomic(meta, json.dumps({"hash": self.campaign.hash, "file": self.campaign.path,
                                            "campaign": self.campaign.identity()}, indent=1))
        else:
            known = json.loads(meta.read_text())
            if not known.get("file") and self.campaign.path:  # a folder from before "file"
                _write_atomic(meta, json.dumps(dict(known, file=self.campaign.path), indent=1))
        return self._read_log()

    def _read_log(self) -> dict[int, dict]:
        log = self.path / ROW_LOG
        if not log.exists():
            return {}
        data = log.read_bytes()
        if data and not data.endswith(b"\n"):  # torn by a kill mid-write: cut it off
            data = data[: data.rfind(b"\n") + 1]
            with open(log, "r+b") as f:
                f.truncate(len(data))
        return _parse_log(data)

    def append(self, row: dict) -> None:
        """Add one finished row to the row log, on disk before this returns."""
        with open(self.path / ROW_LOG, "a") as f:
            f.write(json.dumps(row) + "\n")
            f.flush()
            os.fsync(f.fileno())

    def rows(self) -> list[dict]:
        """Every finished row, sorted by run id."""
        return [r for _, r in sorted(self._read_log().items())]

    def write_tables(self) -> Path:
        """Rebuild ``results.parquet`` and ``results.csv`` from the row log; the Parquet path."""
        import pyarrow as pa
        import pyarrow.csv as pacsv
        import pyarrow.parquet as pq

        rows = self.rows()
        # Table.from_pylist takes its columns from the first row alone: give it all of them.
        columns = list(dict.fromkeys(k for r in rows for k in r))
        table = (pa.Table.from_pylist([{k: r.get(k) for k in columns} for r in rows]) if rows
                 else pa.table({"run_id": pa.array([], pa.int64())}))
        parquet = self.path / PARQUET
        tmp = parquet.with_suffix(".parquet.tmp")
        pq.write_table(table, tmp)
        os.replace(tmp, parquet)
        tmp = self.path / (CSV + ".tmp")
        pacsv.write_csv(table, tmp)
        os.replace(tmp, self.path / CSV)
        return parquet


def read_rows(path: str | Path) -> list[dict]:
    """The rows of a results folder's row log, sorted by run id, touching nothing.

    For readers (``rov evaluate --report``), which may look at a folder a campaign is still
    writing: a last line not yet complete is left out, not cut off as :meth:`ResultsDir.open`
    does (that would tear the line the writer is finishing).

    Parameters
    ----------
    path : path
        The results folder.

    Returns
    -------
    list of dict
        Empty when there is no row log.
    """
    log = Path(path) / ROW_LOG
    if not log.exists():
        return []
    data = log.read_bytes()
    rows = _parse_log(data[: data.rfind(b"\n") + 1])
    return [r for _, r in sorted(rows.items())]


def _parse_log(data: bytes) -> dict[int, dict]:
    """Whole lines of the row log → rows by run id (a re-flown id: the last line wins)."""
    rows = {}
    for line in data.splitlines():
        row = json.loads(line)
        rows[row["run_id"]] = row
    return rows


def _write_atomic(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    os.replace(tmp, path)
