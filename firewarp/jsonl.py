"""Append-only JSON Lines files (`firewarp plan` results, `firewarp solve` paths), read back safely.

Lines are written whole and fsynced, so an interrupted run leaves at most an unfinished last line,
which readers drop. A file with content but none of the expected records is another kind of file
(a database given as --out, say): it is refused rather than appended to or cut.
"""

from __future__ import annotations

import json
from pathlib import Path


class NotJsonLinesError(ValueError):
    """An existing file that holds none of the records it should."""


def read_jsonl(path: Path, required: tuple[str, ...], what: str) -> tuple[list[dict], int, list[str]]:
    """-> (records with every `required` key, in order; the length of the prefix ending with the last
    complete line; notes on lines skipped). `what` names the records in errors ("plan results")."""
    path = Path(path)
    if path.is_dir():
        raise NotJsonLinesError(f"{path} is a directory, not a file of {what}")
    data = path.read_bytes() if path.exists() else b""
    end = data.rfind(b"\n") + 1  # bytes after the last newline are an unfinished line
    notes, records = [], []
    if end < len(data):
        notes.append(f"{path}: dropping an unfinished last line ({len(data) - end} bytes)")
    for lineno, raw in enumerate(data[:end].split(b"\n")[:-1], start=1):
        if not raw.strip():
            continue
        try:
            rec = json.loads(raw)  # (undecodable bytes raise UnicodeDecodeError, a ValueError)
            if not isinstance(rec, dict) or any(k not in rec for k in required):
                raise ValueError(f"not one of the {what}")
        except ValueError as exc:
            notes.append(f"{path}:{lineno}: ignoring unreadable line ({exc})")
            continue
        records.append(rec)
    only_torn_record = end == 0 and data.lstrip().startswith(b"{")  # interrupted during its first write
    if data.strip() and not records and not only_torn_record:
        raise NotJsonLinesError(f"{path} holds no {what} (is it another kind of file?)")
    return records, end, notes
