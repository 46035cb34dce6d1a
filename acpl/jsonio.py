"""The one JSON writer of acpl's outputs: atomic (a reader never sees half a file)."""

from __future__ import annotations

import json
import os


def write_json(path: str, obj) -> None:
    """Write ``obj`` to ``path`` as indented JSON through a temporary file and a rename,
    creating the folder; a crash leaves the old file (or none), never a partial one."""
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        json.dump(obj, f, indent=2)
    os.replace(tmp, path)
