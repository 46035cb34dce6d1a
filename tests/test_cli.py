"""The command line on bad input: exit status 2, one line naming what was wrong, no traceback,
and nothing written or changed."""

import json
import os

import pytest
from test_policy import TINY, synthetic_episode

from acpl.cli import main
from acpl.data import write_store
from acpl.policy import PolicyConfig, train


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory):
    root = tmp_path_factory.mktemp("cli")
    data = str(root / "data")
    write_store(data, [synthetic_episode(i) for i in range(3)], {"task": "synthetic"})
    ck = str(root / "ck")
    train(data, PolicyConfig(frame="oriented", steps=2, **TINY), ck, progress=False)
    return ck


def _copy(ck, dest):
    import shutil

    shutil.copytree(ck, dest)
    return str(dest)


def run(argv, capsys):
    rc = main(argv)
    err = capsys.readouterr().err.strip()
    return rc, err


def test_missing_checkpoint(tmp_path, capsys):
    rc, err = run(["eval", str(tmp_path / "nothing"), "--out", str(tmp_path / "res")], capsys)
    assert rc == 2 and "no checkpoint at" in err and len(err.splitlines()) == 1
    assert not (tmp_path / "res").exists()


@pytest.mark.parametrize("damage, message", [
    (lambda ck: open(os.path.join(ck, "config.json"), "w").write("{not json"), "not a readable checkpoint config"),
    (lambda ck: open(os.path.join(ck, "config.json"), "w").write("[1, 2]"), "not a checkpoint config"),
    (lambda ck: open(os.path.join(ck, "config.json"), "w").write('{"format": "acpl-policy-2"}'),
     "not a complete checkpoint config: it has no policy, state_norm, action_norm"),
    (lambda ck: os.truncate(os.path.join(ck, "model.safetensors"), 100), "does not hold this policy's weights"),
])
def test_damaged_checkpoint(checkpoint, tmp_path, capsys, damage, message):
    ck = _copy(checkpoint, tmp_path / "ck")
    damage(ck)
    rc, err = run(["eval", ck, "--out", str(tmp_path / "res")], capsys)
    assert rc == 2 and message in err and len(err.splitlines()) == 1, err
    assert not (tmp_path / "res").exists()


def test_missing_and_corrupt_datasets(tmp_path, capsys):
    rc, err = run(["train", str(tmp_path / "none"), "--out", str(tmp_path / "ck")], capsys)
    assert rc == 2 and "no dataset" in err
    os.makedirs(tmp_path / "corrupt" / "episodes.zarr")
    rc, err = run(["train", str(tmp_path / "corrupt"), "--out", str(tmp_path / "ck")], capsys)
    assert rc == 2 and len(err.splitlines()) == 1
    assert not (tmp_path / "ck").exists()


@pytest.mark.parametrize("argv, option", [
    (["collect", "rotate-grasp-cup", "--episodes", "0"], "--episodes"),
    (["train", "d", "--steps", "0"], "--steps"),
    (["eval", "ck", "--episodes", "-3"], "--episodes"),
    (["eval", "ck", "--threads", "0"], "--threads"),
    (["eval-task", "cup-rearrangement", "--checkpoints", "c", "--episodes", "0"], "--episodes"),
    (["reproduce", "--jobs", "0"], "--jobs"),
    (["reproduce", "--threads", "0"], "--threads"),
    (["study", "c.json", "--jobs", "0"], "--jobs"),
    (["study", "c.json", "--episodes", "ten"], "--episodes"),
])
def test_non_positive_counts_are_refused_before_anything_runs(tmp_path, capsys, argv, option):
    """reproduce --jobs 0 used to start collecting (and hang): every count is checked by the parser."""
    with pytest.raises(SystemExit) as e:
        main(argv + ["--out", str(tmp_path / "out")])
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert e.value.code == 2 and f"argument {option}: must be" in err, err
    assert not (tmp_path / "out").exists()


def test_bad_configs(tmp_path, capsys):
    bad = tmp_path / "study.json"
    bad.write_text("{broken")
    rc, err = run(["study", str(bad), "--out", str(tmp_path / "s")], capsys)
    assert rc == 2 and "is not valid JSON" in err
    bad.write_text(json.dumps({"variants": [{"name": "a", "frame": "camera"}]}))
    rc, err = run(["study", str(bad), "--out", str(tmp_path / "s")], capsys)
    assert rc == 2 and "unknown frame 'camera'" in err


def test_unknown_names_are_refused_by_the_parser(capsys):
    for argv in (["collect", "make-coffee", "--out", "x"], ["train", "d", "--frame", "camera", "--out", "x"],
                 ["eval-task", "breakfast", "--checkpoints", "c", "--out", "x"]):
        with pytest.raises(SystemExit) as e:
            main(argv)
        assert e.value.code == 2 and "invalid choice" in capsys.readouterr().err


def test_unwritable_output(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("a file, not a folder")
    for argv in (["collect", "place-cup-on-saucer", "--episodes", "1"], ["reproduce", "--tasks", "place-cup-on-saucer"]):
        rc, err = run(argv + ["--out", str(blocker / "d")], capsys)
        assert rc == 2 and len(err.splitlines()) == 1 and str(blocker) in err, err
    assert blocker.read_text() == "a file, not a folder"


def test_train_warns_when_the_loss_stays_on_the_plateau(tmp_path, capsys):
    """A run that ends above PLATEAU_LOSS (here: 3 steps, loss near 1) says so and what to do."""
    from acpl.policy import PLATEAU_LOSS

    data = str(tmp_path / "data")
    write_store(data, [synthetic_episode(i) for i in range(3)], {"task": "synthetic"})
    ck = str(tmp_path / "ck")
    assert main(["train", data, "--steps", "3", "--out", ck]) == 0
    err = capsys.readouterr().err
    with open(os.path.join(ck, "history.json")) as f:
        hist = json.load(f)
    assert hist["plateau"] is True and hist["final_loss"] > PLATEAU_LOSS
    assert f"warning: the loss stayed at {hist['final_loss']:.3f}, above {PLATEAU_LOSS}" in err
    assert "train again with --plateau-restarts 1" in err


def test_a_canonical_grasp_cannot_also_turn(tmp_path, capsys):
    """--canonical-grasp and a grasp range contradict each other: one line, nothing written."""
    out = tmp_path / "demos"
    rc, err = run(["collect", "pour-tea", "--episodes", "1", "--canonical-grasp", "--held-turn", "0", "5",
                   "--out", str(out)], capsys)
    assert rc == 2 and "--canonical-grasp holds every object one way" in err and len(err.splitlines()) == 1
    assert not out.exists()


def test_site_none_on_the_command_line_shows_no_site():
    from acpl.cli import _site

    assert _site("none") is None and _site("None") is None and _site("teapot/spout") == "teapot/spout"
