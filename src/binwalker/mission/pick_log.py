"""`eval pick`'s trial log: every finished trial's record, one JSON line each, written as it
ends, so that an interrupted evaluation keeps what it measured and `--resume` runs only the
trials the log lacks.

The file (`OUT/trials.jsonl`) starts with a header line, `{"eval_pick": OPTIONS}`: the
options that decide a trial's outcome (time limit, segmenter, state source, policy). A resumed
run must ask for the same ones; its trial list (seeds, terrains, types) may differ, and only
the trials of that list are counted. A last line cut off by an interruption is dropped.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from binwalker.errors import UserError, dumps

LOG_NAME = "trials.jsonl"
HEADER_KEY = "eval_pick"


class TrialLog:
    """The trial log at `path` for a run with `options`: a new one (`resume` False: refused
    where the file already holds trials), or the one a run left (`resume` True), whose
    records by scenario name are in `done` (the records read back; `add` only appends)."""

    def __init__(self, path: str | Path, options: dict[str, Any], resume: bool) -> None:
        self.path = Path(path)
        self.options = json.loads(dumps(options))  # as it reads back from the file
        self.done: dict[str, dict[str, Any]] = {}
        if resume:
            self._read()
            return
        if self.path.is_file() and self.path.stat().st_size > 0:
            raise UserError(
                f"{self.path} holds the trials of an earlier evaluation: --resume continues "
                "it, or choose another --out"
            )
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._append({HEADER_KEY: self.options})  # the file is absent or empty

    def add(self, record: dict[str, Any]) -> None:
        """Append one finished trial's record (its `scenario` names it)."""
        self._append(record)

    def _append(self, obj: dict[str, Any]) -> None:
        with self.path.open("a") as f:
            f.write(dumps(obj, indent=None) + "\n")
            f.flush()
            os.fsync(f.fileno())

    def _read(self) -> None:
        if not self.path.is_file():
            raise UserError(
                f"--resume: {self.path} not found: it is written by `binwalker eval pick --out "
                f"{self.path.parent}`"
            )
        text = self.path.read_text()
        if text and not text.endswith("\n"):  # cut off mid-line: keep the whole lines only
            text = text[: text.rfind("\n") + 1]
            self.path.write_text(text)
        lines = text.splitlines()
        header = _parse(lines[0]) if lines else None
        if not isinstance(header, dict) or not isinstance(header.get(HEADER_KEY), dict):
            raise UserError(f"--resume: {self.path} does not start with an eval pick header")
        logged = header[HEADER_KEY]
        differ = sorted(k for k in {*logged, *self.options} if logged.get(k) != self.options.get(k))
        if differ:
            what = ", ".join(
                f"{k} {logged.get(k)!r} there, {self.options.get(k)!r} asked" for k in differ
            )
            raise UserError(f"--resume: {self.path} was run with other options ({what})")
        for n, line in enumerate(lines[1:], start=2):
            rec = _parse(line)
            if not isinstance(rec, dict) or not isinstance(rec.get("scenario"), str):
                raise UserError(f"--resume: {self.path} line {n} is not a trial record")
            self.done[rec["scenario"]] = rec


def _parse(line: str) -> Any:
    try:
        return json.loads(line)
    except json.JSONDecodeError:
        return None
