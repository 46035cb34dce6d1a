"""Writing a benchmark's results: JSON (atomically, acpl's one writer) and its Markdown table beside it."""

from __future__ import annotations

import os

from acpl.jsonio import write_json


def write_results(out: str, res: dict, md: str) -> None:
    """``res`` to ``out`` (JSON) and ``md`` to the same path ending in ``.md``; prints both names."""
    write_json(os.path.abspath(out), res)
    with open(os.path.splitext(out)[0] + ".md", "w") as f:
        f.write(md + "\n")
    print(md)
    print(f"wrote {out}")
