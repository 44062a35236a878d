"""Compare two traces (JSON lines) and name the first step and field where they diverge.

Ignored: transport fields, which differ between runs, processes or restarts without the episode
differing: `sender`, `boot_id`, `seq`, and wall-clock times (`wall_s`, `wall_time`, `stamp`).
Everything else — every message field, command, refusal, reward and state value — must match.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

IGNORED = frozenset({"sender", "boot_id", "seq", "wall_s", "wall_time", "stamp"})


@dataclass
class Divergence:
    line: int          # 1-based line of the trace files
    step: int | None   # the step that line records
    field: str         # path into the line, e.g. messages[7].uav_x[3]
    a: object
    b: object

    def __str__(self) -> str:
        return f"first divergence at step {self.step} (line {self.line}), field {self.field}: {self.a!r} != {self.b!r}"


def _walk(a, b, path: str):
    if isinstance(a, dict) and isinstance(b, dict):
        for key in sorted(set(a) | set(b)):
            if key in IGNORED:
                continue
            sub = f"{path}.{key}" if path else key
            if key not in a or key not in b:
                return sub, a.get(key, "<missing>"), b.get(key, "<missing>")
            found = _walk(a[key], b[key], sub)
            if found:
                return found
        return None
    if isinstance(a, list) and isinstance(b, list):
        for i, (x, y) in enumerate(zip(a, b)):
            found = _walk(x, y, f"{path}[{i}]")
            if found:
                return found
        if len(a) != len(b):
            return f"{path}.length", len(a), len(b)
        return None
    return None if a == b else (path, a, b)


def first_divergence(path_a: str | Path, path_b: str | Path) -> Divergence | None:
    with open(path_a) as fa, open(path_b) as fb:
        line = 0
        while True:
            la, lb = fa.readline(), fb.readline()
            line += 1
            if not la and not lb:
                return None
            if not la or not lb:
                ra = json.loads(la) if la else {}
                rb = json.loads(lb) if lb else {}
                step = (ra or rb).get("step")
                return Divergence(line, step, "<end of trace>", "ended" if not la else "continues",
                                  "ended" if not lb else "continues")
            ra, rb = json.loads(la), json.loads(lb)
            found = _walk(ra, rb, "")
            if found:
                return Divergence(line, ra.get("step", rb.get("step")), *found)
