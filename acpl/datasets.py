"""Reading and converting episodes in every layout acpl knows: its own zarr store
(:mod:`acpl.data`) and LeRobot v3 folders (:mod:`acpl.lerobot`)."""

from __future__ import annotations

from acpl.data import Episode, load_store, write_store
from acpl.errors import InputError
from acpl.lerobot import export_lerobot, is_lerobot, load_lerobot

FORMATS = ("lerobot", "zarr")


def load_episodes(path: str) -> list[Episode]:
    """The episodes at ``path``: a LeRobot v3 folder (it has ``meta/info.json``) or an
    acpl zarr store (``collect``'s output)."""
    return load_lerobot(path) if is_lerobot(path) else load_store(path)


def export(path: str, out: str, fmt: str, robot_type: str = "panda") -> int:
    """Convert the dataset at ``path`` (either layout) to ``fmt`` at ``out``; returns the
    number of episodes written."""
    if fmt not in FORMATS:
        raise InputError(f"unknown dataset format {fmt!r}; choose one of {', '.join(FORMATS)}")
    episodes = load_episodes(path)
    if fmt == "lerobot":
        export_lerobot(episodes, out, robot_type=robot_type)
    else:
        write_store(out, [ep.record() for ep in episodes], {"episodes": len(episodes), "converted_from": path})
    return len(episodes)
