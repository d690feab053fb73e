"""``bench.ppo_update``: update shapes parse or fail clearly; one tiny update is timed."""

import pytest

from epsilon_gym.bench.ppo_update import UpdateShape, main, update_cost


def test_update_shapes_parse_and_bad_ones_name_the_format():
    assert UpdateShape.parse("128x64x512x5") == UpdateShape(128, 64, 512, 5)
    for bad in ("128x64x512", "128x64x0x5", "axbxcxd"):
        with pytest.raises(ValueError, match="N_ENVSxN_STEPSxBATCHxEPOCHS"):
            UpdateShape.parse(bad)


def test_a_tiny_update_is_timed_and_reported(capsys):
    cost = update_cost(UpdateShape(2, 8, 8, 1), repeats=2)
    assert cost.samples == 16 and cost.wall_s > 0 and cost.cpu_s >= 0
    assert cost.per_million_min(cost.wall_s) == pytest.approx(cost.wall_s * 1e6 / 16 / 60)
    assert main(["2x8x16x1", "--repeats", "1"]) == 0
    assert "| 2 x 8 | 16 | 1 |" in capsys.readouterr().out
