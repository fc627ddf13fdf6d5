"""Records of merged jobs (same resolved configuration) counted under each condition."""

from __future__ import annotations


def expand_records(records: list[dict]) -> list[dict]:
    out = []
    for rec in records:
        out.append(rec)
        out += [{**rec, "condition": c, "also": []} for c in rec.get("also", [])]
    return out
