"""EudmConfig: nested sections, from_dict / replace, and errors naming the bad key."""

import dataclasses

import pytest

from epsilon_gym.planners.eudm import EudmConfig
from epsilon_gym.planners.eudm.config import CfbConfig


def test_from_dict_overrides_only_the_named_fields():
    c = EudmConfig.from_dict({"cfb": {"keep_lat_std": 0.175, "return_spread": 0.0},
                              "tree": {"height": 4}})
    assert c.cfb.keep_lat_std == 0.175 and c.cfb.return_spread == 0.0
    assert c.tree.height == 4 and c.tree.horizon == 4.0
    base = EudmConfig()
    assert c.cfb.settle_lat_std == base.cfb.settle_lat_std and c.rss == base.rss
    assert EudmConfig.from_dict({}) == base


def test_replace_keeps_the_other_sections_and_fields():
    base = EudmConfig.from_dict({"rss": {"rho": 0.3}})
    c = base.replace(cfb={"branch_prob": 0.2})
    assert c.cfb.branch_prob == 0.2 and c.rss.rho == 0.3
    assert c.cfb == dataclasses.replace(CfbConfig(), branch_prob=0.2)


def test_sections_are_frozen():
    with pytest.raises(dataclasses.FrozenInstanceError):
        EudmConfig().cfb.branch_prob = 0.5


@pytest.mark.parametrize("data, match", [
    ({"cfb_keep_lat_std": 0.175}, "cfb_keep_lat_std"),
    ({"cfb": {"keep_std": 0.1}}, "EudmConfig.cfb: unknown key 'keep_std'"),
    ({"cfb": 0.1}, "EudmConfig.cfb: expected a mapping"),
])
def test_from_dict_names_the_bad_key(data, match):
    with pytest.raises(ValueError, match=match):
        EudmConfig.from_dict(data)


def test_the_calibration_benchmark_earlier_model_is_a_valid_override():
    from epsilon_gym.bench.calibration import EARLIER_LANE_KEEPING

    c = EudmConfig.from_dict(EARLIER_LANE_KEEPING)
    assert (c.cfb.keep_lat_std, c.cfb.return_spread, c.cfb.settle_lat_std) == (0.175, 0.0, 0.0)
