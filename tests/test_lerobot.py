"""LeRobot v3 export and import. LeRobot itself (0.4.4 pins torch < 2.11) cannot be
installed beside acpl's torch here, so the files are checked with pyarrow against the
v3.0 layout LeRobot's code reads (meta/info.json, meta/episodes, meta/tasks.parquet,
data/chunk-000/file-000.parquet)."""

import json
import os

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from test_policy import TINY, synthetic_episode

from acpl.cli import main
from acpl.data import DatasetError, load_store, write_store
from acpl.datasets import export, load_episodes
from acpl.geometry import make_pose, rot_z
from acpl.lerobot import ATTRS_COLUMN, export_lerobot, load_lerobot
from acpl.policy import PolicyConfig, training_data


def recorded(seed: int, T: int = 30) -> dict:
    ep = synthetic_episode(seed, T)
    ep["attrs"]["task"] = "synthetic" if seed % 2 else "other"
    ep["afford/cup/handle"] = np.broadcast_to(make_pose(rot_z(0.1 * seed), [0.5, 0.1, 0.05]), (T, 4, 4)).copy()
    ep["afford/saucer/centre"] = ep["T_world_afford"].copy()
    ep["success"] = (np.arange(T) >= T - 5).astype(float)
    return ep


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    path = str(tmp_path_factory.mktemp("lr") / "store")
    write_store(path, [recorded(i, T=20 + i) for i in range(3)], {})
    return path


def assert_same(a, b):
    assert len(a) == len(b)
    for x, y in zip(a, b):
        for k in ("T_world_tool", "T_world_afford", "T_world_cmd", "gripper", "gripper_cmd", "progress",
                  "p_world_tool_start", "p_world_reference"):
            np.testing.assert_allclose(getattr(x, k), getattr(y, k), rtol=0, atol=1e-9, err_msg=k)
        if x.success is None:
            assert y.success is None
        else:
            np.testing.assert_array_equal(x.success, y.success)
        assert x.extras.keys() == y.extras.keys()
        for k in x.extras:
            np.testing.assert_allclose(x.extras[k], y.extras[k], rtol=0, atol=1e-9, err_msg=k)
        assert x.attrs == y.attrs


def test_round_trip_loses_nothing(store, tmp_path):
    out = str(tmp_path / "lr")
    export(store, out, "lerobot")
    assert_same(load_store(store), load_lerobot(out))
    back = str(tmp_path / "zarr")
    export(out, back, "zarr")  # and on to acpl's store again
    assert_same(load_store(store), load_store(back))
    assert not os.path.exists(out + ".partial")


def test_layout_is_lerobot_v3(store, tmp_path):
    out = str(tmp_path / "lr")
    export(store, out, "lerobot", robot_type="franka")
    info = json.load(open(os.path.join(out, "meta", "info.json")))
    assert info["codebase_version"] == "v3.0" and info["fps"] == 10 and info["robot_type"] == "franka"
    assert info["total_episodes"] == 3 and info["total_frames"] == 20 + 21 + 22 and info["total_tasks"] == 2
    assert info["data_path"].format(chunk_index=0, file_index=0) == "data/chunk-000/file-000.parquet"
    table = pq.read_table(os.path.join(out, "data", "chunk-000", "file-000.parquet"))
    # as Hugging Face datasets stores LeRobot's features: shape (1,) a scalar, (n,) a fixed-size list
    assert table.schema.field("observation.gripper").type == pa.float64()
    assert table.schema.field("timestamp").type == pa.float32()
    assert table.schema.field("observation.tool_pose").type == pa.list_(pa.float64(), 16)
    assert table.schema.field("action").type == pa.list_(pa.float64(), 17)
    assert table.schema.field("next.success").type == pa.bool_()  # as LeRobot's pusht datasets flag success
    data = table.to_pydict()
    for k, f in info["features"].items():
        assert k in data, k
        assert len(np.asarray(data[k][0]).reshape(-1)) == f["shape"][0], k
    assert data["index"] == list(range(63))
    assert data["frame_index"][:21] == list(range(20)) + [0]
    eps = pq.read_table(os.path.join(out, "meta", "episodes", "chunk-000", "file-000.parquet")).to_pydict()
    assert eps["length"] == [20, 21, 22]
    assert eps["dataset_from_index"] == [0, 20, 41] and eps["dataset_to_index"] == [20, 41, 63]
    assert eps["tasks"] == [["other"], ["synthetic"], ["other"]]
    tasks = pq.read_table(os.path.join(out, "meta", "tasks.parquet"))
    assert tasks.to_pydict() == {"task_index": [0, 1], "task": ["other", "synthetic"]}
    assert json.loads(tasks.schema.metadata[b"pandas"])["index_columns"] == ["task"]  # pandas reads task as index
    idx = dict(zip(tasks.column("task").to_pylist(), tasks.column("task_index").to_pylist()))
    assert data["task_index"][0] == idx["other"] and data["task_index"][20] == idx["synthetic"]
    stats = json.load(open(os.path.join(out, "meta", "stats.json")))
    tool = np.asarray(data["observation.tool_pose"])
    np.testing.assert_allclose(stats["observation.tool_pose"]["mean"], tool.mean(0))
    assert stats["action"]["count"] == [63]
    np.testing.assert_allclose(np.asarray(data["action"])[20, :16].reshape(4, 4),
                               load_store(store)[1].T_world_cmd[0])  # the commanded pose, row-major


def test_training_reads_lerobot_like_zarr(store, tmp_path):
    out = str(tmp_path / "lr")
    export(store, out, "lerobot")
    cfg = PolicyConfig(steps=2, **TINY).validate()
    *_, s_a, a_a = training_data(store, cfg)
    *_, s_b, a_b = training_data(out, cfg)
    np.testing.assert_allclose(s_a, s_b, atol=1e-9)
    np.testing.assert_allclose(a_a, a_b, atol=1e-9)


def test_foreign_dataset_gets_defaults(store, tmp_path):
    """A LeRobot dataset recorded elsewhere has no acpl attributes nor progress."""
    out = str(tmp_path / "lr")
    export(store, out, "lerobot")
    p = os.path.join(out, "meta", "episodes", "chunk-000", "file-000.parquet")
    pq.write_table(pq.read_table(p).drop_columns([ATTRS_COLUMN]), p)
    p = os.path.join(out, "data", "chunk-000", "file-000.parquet")
    pq.write_table(pq.read_table(p).drop_columns(["progress"]), p)
    eps = load_episodes(out)
    ref = load_store(store)
    assert eps[2].attrs["success"] is True
    np.testing.assert_allclose(eps[2].p_world_tool_start, ref[2].T_world_tool[0, :3, 3])
    np.testing.assert_allclose(eps[2].progress, np.linspace(0, 1, 22))


def test_bad_lerobot_folders_give_clear_errors(store, tmp_path):
    out = str(tmp_path / "lr")
    export(store, out, "lerobot")
    info_path = os.path.join(out, "meta", "info.json")
    info = json.load(open(info_path))
    json.dump({**info, "codebase_version": "v2.1"}, open(info_path, "w"))
    with pytest.raises(DatasetError, match=r"version 'v2.1'; acpl reads v3.x"):
        load_lerobot(out)
    feats = {k: v for k, v in info["features"].items() if k != "observation.affordance_pose"}
    json.dump({**info, "features": feats}, open(info_path, "w"))
    with pytest.raises(DatasetError, match="lacks the features observation.affordance_pose"):
        load_lerobot(out)
    json.dump(info, open(info_path, "w"))
    open(os.path.join(out, "data", "chunk-000", "file-000.parquet"), "wb").write(b"not parquet")
    with pytest.raises(DatasetError, match="unreadable"):
        load_lerobot(out)
    with pytest.raises(DatasetError, match="no episodes"):
        export_lerobot([], str(tmp_path / "none"))


def test_cli_export(store, tmp_path, capsys):
    out = str(tmp_path / "lr")
    assert main(["export", store, "--out", out]) == 0
    assert "wrote 3 episodes" in capsys.readouterr().out
    assert main(["export", str(tmp_path / "missing"), "--out", out]) == 2
    assert "no dataset" in capsys.readouterr().err


def test_a_mix_of_recorded_and_unrecorded_success_is_refused(tmp_path):
    eps = [recorded(0), recorded(1)]
    del eps[1]["success"]
    path = str(tmp_path / "mixed")
    write_store(path, eps, {})
    with pytest.raises(DatasetError, match=r"episodes \[1\] have no per-step success"):
        export(path, str(tmp_path / "lr"), "lerobot")
