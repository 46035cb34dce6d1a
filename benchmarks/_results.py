"""Writing a benchmark's results: JSON (atomically, acpl's one writer) and its Markdown table beside it."""

from __future__ import annotations

import os

from acpl.jsonio import write_json, write_text


def write_results(out: str, res: dict, md: str) -> None:
    """``res`` to ``out`` (JSON) and ``md`` to the same path ending in ``.md``; prints both names."""
    write_json(os.path.abspath(out), res)
    write_text(os.path.splitext(os.path.abspath(out))[0] + ".md", md + "\n")
    print(md)
    print(f"wrote {out}")
