"""Object instances (Fig. 9): families of sizes, held-out instances in worlds and evaluation."""

import numpy as np
import pytest

from acpl.collect import record_episode
from acpl.data import load_store, write_store
from acpl.errors import InputError
from acpl.evaluate import evaluate, instance_of_episode
from acpl.perception.sources import make_env
from acpl.runtime import ReplayPolicy
from acpl.sim.instances import FAMILIES, check_instance, describe, instance, instance_objects
from acpl.sim.objects import TEA_SET
from acpl.sim.world import World, site_in_object


def test_instance_zero_is_the_nominal_tea_set_and_others_are_drawn_in_their_ranges():
    for category in TEA_SET:
        assert instance(category, 0) is TEA_SET[category]
    for category, family in FAMILIES.items():
        seen = set()
        for k in range(1, 6):
            obj = instance(category, k)
            assert obj == instance(category, k)  # the same instance on every call
            for p, (lo, hi) in family.items():
                assert lo <= getattr(obj, p) <= hi, (category, k, p)
            seen.add(tuple(describe(obj).values()))
        assert len(seen) == 5 and tuple(describe(TEA_SET[category]).values()) not in seen
    assert instance("basin", 3) is TEA_SET["basin"]  # no family: always nominal


@pytest.mark.parametrize("bad", [-1, 1.5, True, "2"])
def test_bad_instance_numbers_are_refused(bad):
    with pytest.raises(InputError, match="instance number"):
        check_instance(bad)
    with pytest.raises(InputError, match="unknown object"):
        instance("mug", 1)


def test_an_instance_world_carries_its_affordance_sites_where_its_sizes_put_them():
    env = make_env("pour-tea", "ood", instance=4)
    cup, teapot = instance("cup", 4), instance("teapot", 4)
    assert env.world.objects == {"teapot": teapot, "cup": cup}
    model = env.world.model
    assert np.allclose(site_in_object(model, "cup/rim")[:3, 3], [0, 0, cup.height], atol=1e-6)
    assert np.allclose(site_in_object(model, "teapot/spout")[:3, 3], teapot.spout_tip, atol=1e-6)
    nominal = World(["teapot", "cup"]).model
    assert not np.allclose(site_in_object(nominal, "teapot/spout")[:3, 3], teapot.spout_tip, atol=1e-3)
    with pytest.raises(InputError, match="not both"):
        make_env("pour-tea", "ood", world=World(instance_objects(["teapot", "cup"], 4)), instance=4)


def test_evaluation_on_instances_cycles_through_them_and_counts_each(tmp_path):
    assert [instance_of_episode(j, 3) for j in range(5)] == [1, 2, 3, 1, 2]
    assert instance_of_episode(7, 0) == 0
    env = make_env("pick-spoon", "train", start="home")
    write_store(str(tmp_path / "d"), [record_episode(env, seed=3)], {})
    policy = ReplayPolicy(load_store(str(tmp_path / "d"))[0])
    res = evaluate(policy, "pick-spoon", "train", 2, 3, progress=False, instances=2)
    assert [e["instance"] for e in res["per_episode"]] == [1, 2]
    assert set(res["instances"]) == {"1", "2"}
    assert res["instances"]["2"]["objects"]["spoon"] == describe(instance("spoon", 2))
    assert sum(v["successes"] for v in res["instances"].values()) == round(res["success_rate"] * 2)
    with pytest.raises(InputError, match="instances must be"):
        evaluate(policy, "pick-spoon", "train", 1, 3, progress=False, instances=-1)
