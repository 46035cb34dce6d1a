"""LeRobot dataset v3.0 export and import (parquet through pyarrow).

The layout follows LeRobot's ``CODEBASE_VERSION = "v3.0"``::

    DIR/meta/info.json                          fps, robot type, features, path templates
    DIR/meta/stats.json                         per feature: mean, std, min, max, count
    DIR/meta/tasks.parquet                      task (index) -> task_index
    DIR/meta/episodes/chunk-000/file-000.parquet  one row an episode: length, tasks,
                                                dataset_from_index / dataset_to_index,
                                                data/chunk_index, data/file_index, acpl/attrs
    DIR/data/chunk-000/file-000.parquet          one row a frame

Every frame holds LeRobot's default columns (``timestamp``, ``frame_index``,
``episode_index``, ``index``, ``task_index``) and acpl's features, poses in the
robot-base (world) frame, metres, as 4x4 matrices flattened row-major (16 values;
nothing is lost to a rotation parametrisation):

``observation.tool_pose``        T_world_tool, the tool (grasp site)
``observation.affordance_pose``  T_world_afford, the sub-task's affordance frame
``observation.gripper``          measured closure 0..1
``action``                       T_world_cmd (16) then the gripper command 0/1 (1)
``progress``                     linear 0 -> 1 over the sub-task
``next.success``                 the sub-task's success predicate after the frame's action (when recorded)
``observation.affordance.<site>``  every other affordance frame (``/`` written ``.``)

Values are float64. The episode's acpl attributes (task, split, seed, success, the
tool's start and the reference point the frames face) ride along as JSON in the
episodes table. An export is written to ``DIR.partial`` and renamed when complete.
"""

from __future__ import annotations

import glob
import json
import os
import shutil

import numpy as np

from acpl.data import EXTRA_PREFIX, DatasetError, Episode, make_episode
from acpl.jsonio import write_json

CODEBASE_VERSION = "v3.0"
FPS = 10
DATA_PATH = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
EPISODES_PATH = "meta/episodes/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
TASKS_PATH = "meta/tasks.parquet"
INFO_PATH = "meta/info.json"
STATS_PATH = "meta/stats.json"

TOOL, AFFORD, GRIPPER, ACTION, PROGRESS = (
    "observation.tool_pose", "observation.affordance_pose", "observation.gripper", "action", "progress")
SUCCESS = "next.success"  # LeRobot's name for a per-frame success flag (its pusht datasets)
EXTRA_FEATURE = "observation.affordance."
ATTRS_COLUMN = "acpl/attrs"
DEFAULT_COLUMNS = ("timestamp", "frame_index", "episode_index", "index", "task_index")
_MATRIX_NAMES = [f"m{r}{c}" for r in range(4) for c in range(4)]


def _pa():
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError as e:  # a dependency; only a broken install lacks it
        raise DatasetError("LeRobot datasets need pyarrow: pip install pyarrow") from e
    return pa, pq


def is_lerobot(path: str) -> bool:
    """Whether ``path`` is a folder with a LeRobot ``meta/info.json``."""
    return os.path.isfile(os.path.join(path, INFO_PATH))


def _features(extra_sites: list[str], success: bool = False) -> dict[str, dict]:
    pose = {"dtype": "float64", "shape": [16], "names": _MATRIX_NAMES}
    feats = {
        "timestamp": {"dtype": "float32", "shape": [1], "names": None},
        "frame_index": {"dtype": "int64", "shape": [1], "names": None},
        "episode_index": {"dtype": "int64", "shape": [1], "names": None},
        "index": {"dtype": "int64", "shape": [1], "names": None},
        "task_index": {"dtype": "int64", "shape": [1], "names": None},
        TOOL: dict(pose),
        AFFORD: dict(pose),
        GRIPPER: {"dtype": "float64", "shape": [1], "names": ["closure"]},
        ACTION: {"dtype": "float64", "shape": [17], "names": _MATRIX_NAMES + ["gripper"]},
        PROGRESS: {"dtype": "float64", "shape": [1], "names": ["progress"]},
    }
    if success:
        feats[SUCCESS] = {"dtype": "bool", "shape": [1], "names": None}
    for site in extra_sites:
        feats[EXTRA_FEATURE + site.replace("/", ".")] = dict(pose)
    return feats


def _frame_values(ep: Episode) -> dict[str, np.ndarray]:
    """The episode's acpl features, (T, D) each."""
    T = len(ep)
    vals = {
        TOOL: ep.T_world_tool.reshape(T, 16),
        AFFORD: ep.T_world_afford.reshape(T, 16),
        GRIPPER: ep.gripper.reshape(T, 1),
        ACTION: np.concatenate([ep.T_world_cmd.reshape(T, 16), ep.gripper_cmd.reshape(T, 1)], axis=1),
        PROGRESS: ep.progress.reshape(T, 1),
    }
    if ep.success is not None:
        vals[SUCCESS] = ep.success.astype(bool).reshape(T, 1)
    for k, v in ep.extras.items():
        vals[EXTRA_FEATURE + k[len(EXTRA_PREFIX):].replace("/", ".")] = v.reshape(T, 16)
    return vals


def _column(pa, v: np.ndarray):
    """A feature column as LeRobot (through Hugging Face datasets) stores it: a scalar for
    shape (1,), a fixed-size list for (n,)."""
    if v.ndim == 1 or v.shape[1] == 1:
        return pa.array(v.reshape(len(v)))
    return pa.FixedSizeListArray.from_arrays(pa.array(v.reshape(-1)), v.shape[1])


def _tasks_table(pa, tasks: list[str]):
    """meta/tasks.parquet as LeRobot writes it with pandas: ``task_index`` by ``task``,
    the task strings being the frame's index (recorded in the pandas metadata)."""
    meta = {
        "index_columns": ["task"],
        "column_indexes": [{"name": None, "field_name": None, "pandas_type": "unicode", "numpy_type": "object",
                            "metadata": {"encoding": "UTF-8"}}],
        "columns": [
            {"name": "task_index", "field_name": "task_index", "pandas_type": "int64", "numpy_type": "int64",
             "metadata": None},
            {"name": "task", "field_name": "task", "pandas_type": "unicode", "numpy_type": "object", "metadata": None},
        ],
        "creator": {"library": "pyarrow", "version": pa.__version__},
        "pandas_version": "2.2.0",
    }
    table = pa.table({"task_index": pa.array(range(len(tasks)), pa.int64()), "task": pa.array(tasks, pa.string())})
    return table.replace_schema_metadata({b"pandas": json.dumps(meta).encode()})


def export_lerobot(episodes: list[Episode], out: str, robot_type: str = "panda", fps: int = FPS) -> dict:
    """Write ``episodes`` as a LeRobot v3.0 dataset at ``out`` (replacing it); returns its info."""
    pa, pq = _pa()
    if not episodes:
        raise DatasetError("nothing to export: the dataset holds no episodes")
    sites = sorted({k[len(EXTRA_PREFIX):] for ep in episodes for k in ep.extras})
    for i, ep in enumerate(episodes):
        have = {k[len(EXTRA_PREFIX):] for k in ep.extras}
        if have != set(sites):
            raise DatasetError(f"episode {i} records affordances {sorted(have)}, others {sites}: "
                               "a LeRobot dataset has one set of features")
    recorded = [ep.success is not None for ep in episodes]
    if any(recorded) and not all(recorded):
        raise DatasetError(f"episodes {[i for i, r in enumerate(recorded) if not r]} have no per-step success, the others "
                           "have: a LeRobot dataset has one set of features")
    tasks = sorted({str(ep.attrs.get("task", "unknown")) for ep in episodes})
    task_index = {t: i for i, t in enumerate(tasks)}
    features = _features(sites, success=all(recorded))

    columns: dict[str, list] = {k: [] for k in features}
    ep_rows: dict[str, list] = {k: [] for k in ("episode_index", "tasks", "length", "data/chunk_index", "data/file_index",
                                                "dataset_from_index", "dataset_to_index",
                                                "meta/episodes/chunk_index", "meta/episodes/file_index", ATTRS_COLUMN)}
    start = 0
    for e, ep in enumerate(episodes):
        T = len(ep)
        task = str(ep.attrs.get("task", "unknown"))
        columns["timestamp"].append(np.arange(T, dtype=np.float32) / np.float32(fps))
        columns["frame_index"].append(np.arange(T, dtype=np.int64))
        columns["episode_index"].append(np.full(T, e, dtype=np.int64))
        columns["index"].append(np.arange(start, start + T, dtype=np.int64))
        columns["task_index"].append(np.full(T, task_index[task], dtype=np.int64))
        for k, v in _frame_values(ep).items():
            columns[k].append(v)
        attrs = ep.record()["attrs"]
        for k, v in (("episode_index", e), ("tasks", [task]), ("length", T), ("data/chunk_index", 0),
                     ("data/file_index", 0), ("dataset_from_index", start), ("dataset_to_index", start + T),
                     ("meta/episodes/chunk_index", 0), ("meta/episodes/file_index", 0),
                     (ATTRS_COLUMN, json.dumps(attrs, sort_keys=True))):
            ep_rows[k].append(v)
        start += T

    tmp = out.rstrip("/") + ".partial"
    shutil.rmtree(tmp, ignore_errors=True)
    data = {k: np.concatenate(v) for k, v in columns.items()}
    table = pa.table({k: _column(pa, v) for k, v in data.items()})
    path = os.path.join(tmp, DATA_PATH.format(chunk_index=0, file_index=0))
    os.makedirs(os.path.dirname(path))
    pq.write_table(table, path)
    path = os.path.join(tmp, EPISODES_PATH.format(chunk_index=0, file_index=0))
    os.makedirs(os.path.dirname(path))
    pq.write_table(pa.table(ep_rows), path)
    pq.write_table(_tasks_table(pa, tasks), os.path.join(tmp, TASKS_PATH))

    stats = {}
    for k, v in data.items():
        v = v.reshape(len(v), -1).astype(np.float64)
        stats[k] = {"mean": v.mean(0).tolist(), "std": v.std(0).tolist(), "min": v.min(0).tolist(),
                    "max": v.max(0).tolist(), "count": [len(v)]}
    write_json(os.path.join(tmp, STATS_PATH), stats)
    info = {
        "codebase_version": CODEBASE_VERSION,
        "robot_type": robot_type,
        "fps": fps,
        "features": features,
        "total_episodes": len(episodes),
        "total_frames": start,
        "total_tasks": len(tasks),
        "chunks_size": 1000,
        "data_files_size_in_mb": 100,
        "video_files_size_in_mb": 200,
        "data_path": DATA_PATH,
        "video_path": None,
        "splits": {"train": f"0:{len(episodes)}"},
    }
    write_json(os.path.join(tmp, INFO_PATH), info)
    if os.path.exists(out):
        shutil.rmtree(out)
    os.replace(tmp, out)
    return info


def _read(path: str, what: str):
    _, pq = _pa()
    try:
        return pq.read_table(path)
    except Exception as e:  # pyarrow raises several types for damaged files
        raise DatasetError(f"{what} {path!r} is unreadable: {e}") from e


def load_lerobot(path: str) -> list[Episode]:
    """Read a LeRobot v3.x dataset folder as acpl episodes, validated.

    It needs the features ``observation.tool_pose``, ``observation.affordance_pose``,
    ``observation.gripper`` and ``action`` (see the module's docstring);
    ``progress`` defaults to linear over each episode. Attributes an acpl export
    carries (``acpl/attrs``) come back; a foreign dataset's episodes count as
    successful, with the tool's first position as its start and the robot base as
    the reference point.
    """
    info_path = os.path.join(path, INFO_PATH)
    if not os.path.isfile(info_path):
        raise DatasetError(f"no LeRobot dataset at {path!r} (expected {info_path})")
    try:
        with open(info_path) as f:
            info = json.load(f)
    except (OSError, json.JSONDecodeError) as e:
        raise DatasetError(f"LeRobot info {info_path!r} is unreadable: {e}") from e
    version = str(info.get("codebase_version", ""))
    if not version.startswith("v3."):
        raise DatasetError(f"LeRobot dataset {path!r} is version {version!r}; acpl reads v3.x "
                           "(convert older ones with LeRobot's convert_dataset_v21_to_v30)")
    feats = info.get("features", {})
    missing = [k for k in (TOOL, AFFORD, GRIPPER, ACTION) if k not in feats]
    if missing:
        raise DatasetError(f"LeRobot dataset {path!r} lacks the features {', '.join(missing)} "
                           f"(it has {', '.join(sorted(feats)) or 'none'})")
    files = sorted(glob.glob(os.path.join(path, "data", "chunk-*", "file-*.parquet")))
    if not files:
        raise DatasetError(f"LeRobot dataset {path!r} has no data files under data/chunk-*/")
    import pyarrow as pa

    frames = pa.concat_tables([_read(f, "LeRobot data file") for f in files])
    ep_files = sorted(glob.glob(os.path.join(path, "meta", "episodes", "chunk-*", "file-*.parquet")))
    attrs_of: dict[int, dict] = {}
    for f in ep_files:
        t = _read(f, "LeRobot episodes file").to_pydict()
        if ATTRS_COLUMN in t:
            for e, a in zip(t["episode_index"], t[ATTRS_COLUMN]):
                attrs_of[int(e)] = json.loads(a)
    cols = frames.column_names
    for k in ("episode_index", "frame_index"):
        if k not in cols:
            raise DatasetError(f"LeRobot dataset {path!r}: the data files lack the column {k!r}")
    ep_idx = frames.column("episode_index").to_numpy()
    order = np.lexsort((frames.column("frame_index").to_numpy(), ep_idx))

    def matrix(name: str) -> np.ndarray:
        col = frames.column(name).combine_chunks()
        if pa.types.is_fixed_size_list(col.type):
            v = col.flatten().to_numpy(zero_copy_only=False).reshape(len(col), col.type.list_size)
        else:  # scalars, or variable-length lists
            v = np.asarray(col.to_pylist(), dtype=np.float64).reshape(len(col), -1)
        return v.astype(np.float64)[order]

    values = {k: matrix(k) for k in cols
              if k in (TOOL, AFFORD, GRIPPER, ACTION, PROGRESS, SUCCESS) or k.startswith(EXTRA_FEATURE)}
    ep_idx = ep_idx[order]
    out = []
    for e in np.unique(ep_idx):
        rows = ep_idx == e
        T = int(rows.sum())
        where = f"episode {int(e)} of {path!r}"
        try:
            act = values[ACTION][rows]
            arrays = {
                "T_world_tool": values[TOOL][rows].reshape(T, 4, 4),
                "T_world_afford": values[AFFORD][rows].reshape(T, 4, 4),
                "T_world_cmd": act[:, :16].reshape(T, 4, 4),
                "gripper": values[GRIPPER][rows][:, 0],
                "gripper_cmd": act[:, 16],
                "progress": values[PROGRESS][rows][:, 0] if PROGRESS in values else np.linspace(0.0, 1.0, T),
            }
            if SUCCESS in values:
                arrays["success"] = values[SUCCESS][rows][:, 0]
            for k in values:
                if k.startswith(EXTRA_FEATURE):
                    arrays[EXTRA_PREFIX + k[len(EXTRA_FEATURE):].replace(".", "/", 1)] = values[k][rows].reshape(T, 4, 4)
        except (ValueError, IndexError) as err:
            raise DatasetError(f"{where}: a pose feature is not 16 values a frame, or the action not 17 ({err})") from err
        attrs = attrs_of.get(int(e)) or {
            "task": None, "split": "train", "seed": int(e), "success": True,
            "p_world_tool_start": arrays["T_world_tool"][0, :3, 3].tolist(), "p_world_reference": [0.0, 0.0, 0.0]}
        out.append(make_episode(arrays, attrs, where))
    return out
