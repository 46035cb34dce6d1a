"""acpl render --rerun: the 3-D recording, read back with rerun's own reader."""

import numpy as np
import pytest

rr = pytest.importorskip("rerun")  # in the dev extra, so CI runs this
from rerun.chunk import RrdReader  # noqa: E402
from test_policy import TINY  # noqa: E402

from acpl.cli import main  # noqa: E402
from acpl.collect import collect  # noqa: E402
from acpl.errors import InputError  # noqa: E402
from acpl.policy import PolicyConfig, train  # noqa: E402
from acpl.render import render  # noqa: E402
from acpl.sim.demo import make_demonstrator  # noqa: E402
from acpl.sim.env import TeaEnv  # noqa: E402


def read(path: str) -> dict[str, list]:
    """Every entity's chunks as record batches, by entity path."""
    out: dict[str, list] = {}
    for c in RrdReader(path).stream().to_chunks():
        out.setdefault(str(c.entity_path), []).append(c.to_record_batch())
    return out


def column(batches: list, name: str) -> np.ndarray:
    """The values of component column ``name`` over the ``step`` timeline, in step order."""
    rows = [(t, np.asarray(v, dtype=float).reshape(-1)) for b in batches if name in b.schema.names
            for t, v in zip(b.column("step").to_pylist(), b.column(name).to_pylist()) if v]
    return np.stack([v for _, v in sorted(rows, key=lambda r: r[0])])


def test_a_demonstration_is_logged_frame_by_frame(tmp_path):
    path = str(tmp_path / "demo.rrd")
    drawn = render("pick-spoon", "train", 0, None, rerun=path)
    data = read(path)
    for entity in ("/world/tool", "/world/affordance", "/world/frame", "/world/objects/spoon", "/world/objects/basin",
                   "/plots/gripper", "/camera/scene"):
        assert entity in data, (entity, sorted(data))
    logged = column(data["/world/tool"], "Transform3D:translation")
    assert len(logged) == drawn
    env = TeaEnv("pick-spoon", "train")  # the same demonstration again, deterministic
    env.reset(seed=0)
    want = [env.world.robot.tool_pose()[:3, 3]]
    for T, g in make_demonstrator(env.task, env.world, 0).run():
        env.step_pose(T, g)
        want.append(env.world.robot.tool_pose()[:3, 3])
    np.testing.assert_allclose(logged, np.array(want), atol=1e-6)  # float32 in the file
    # the spoon's handle rides up in the hand, the frame drawn stays where it lay (SubTask.afford_grasped)
    handle = column(data["/world/affordance"], "Transform3D:translation")
    frame = column(data["/world/frame"], "Transform3D:translation")
    assert np.ptp(handle[:, 2]) > 0.05
    np.testing.assert_allclose(frame, np.broadcast_to(handle[0], frame.shape), atol=1e-6)


def test_a_rollout_logs_its_predicted_chunks(tmp_path):
    data_dir = str(tmp_path / "d")
    collect("pick-spoon", 2, "train", 0, data_dir, progress=False)
    train(data_dir, PolicyConfig(steps=3, **TINY).validate(), str(tmp_path / "ck"), progress=False)
    path = str(tmp_path / "rollout.rrd")
    assert main(["render", "pick-spoon", "--policy", str(tmp_path / "ck"), "--rerun", path]) == 0
    data = read(path)
    strips = [s for b in data["/world/chunk"] if "LineStrips3D:strips" in b.schema.names
              for s in b.column("LineStrips3D:strips").to_pylist() if s]
    assert len(strips) >= 2 and all(len(s[0]) == 16 for s in strips)  # one 16-step path a chunk
    assert "/plots/progress" in data


def test_bad_render_requests_are_refused(tmp_path):
    with pytest.raises(InputError, match="end in .rrd"):
        render("pick-spoon", "train", 0, None, rerun=str(tmp_path / "x.mp4"))
    with pytest.raises(InputError, match="give --out"):
        render("pick-spoon", "train", 0, None)
