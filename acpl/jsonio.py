"""The one writer of acpl's JSON and text outputs: atomic (a reader never sees half a file)."""

from __future__ import annotations

import json
import os


def write_text(path: str, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file and a rename, creating the
    folder; a crash leaves the old file (or none), never a partial one."""
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        f.write(text)
    os.replace(tmp, path)


def write_json(path: str, obj) -> None:
    """Write ``obj`` to ``path`` as indented JSON, atomically (:func:`write_text`)."""
    write_text(path, json.dumps(obj, indent=2))
