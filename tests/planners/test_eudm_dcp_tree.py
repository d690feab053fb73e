import numpy as np
import pytest

from epsilon_gym.planners.eudm.dcp_tree import (
    PlanMemory,
    classify,
    enumerate_sequences,
    layer_durations,
    layer_steps,
    next_decision_point,
    ongoing_action,
    sequence_name,
)
from epsilon_gym.traffic.state import KEEP, LEFT, RIGHT

EXPECTED = {
    KEEP: {"KLLLL", "KRRRR", "KKLLL", "KKRRR", "KKKLL", "KKKRR", "KKKKL", "KKKKR", "KKKKK"},
    LEFT: {"LKKKK", "LLKKK", "LLLKK", "LLLLK", "LLLLL"},
    RIGHT: {"RKKKK", "RRKKK", "RRRKK", "RRRRK", "RRRRR"},
}


@pytest.mark.parametrize("ongoing,count", [(KEEP, 27), (LEFT, 15), (RIGHT, 15)])
def test_counts_and_sequences(ongoing, count):
    lat, lon = enumerate_sequences(ongoing, 5)
    assert lat.shape == (count, 5) and lon.shape == (count,)
    names = {sequence_name(a, o) for a, o in zip(lat, lon, strict=True)}
    assert len(names) == count  # no duplicates
    for letter in "AMD":
        got = {n.split("/")[0] for n in names if n.endswith("/" + letter)}
        assert got == EXPECTED[ongoing]
    assert np.all(lat[:, 0] == ongoing)  # ongoing action kept in the first layer
    switches = (np.diff(lat, axis=1) != 0).sum(axis=1)
    assert switches.max() <= 1
    adjacent = {(int(a), int(b)) for row in lat for a, b in zip(row[:-1], row[1:], strict=True)}
    assert (LEFT, RIGHT) not in adjacent and (RIGHT, LEFT) not in adjacent


def test_classify():
    lat = np.array([[0, 0, 1, 1, 1], [1, 1, 0, 0, 0], [0, 0, 0, 0, 0], [2, 2, 2, 2, 2]])
    c = classify(lat)
    assert c.direction.tolist() == [LEFT, LEFT, KEEP, RIGHT]
    assert c.change_layer.tolist() == [2, 0, -1, 0]
    assert c.cancel.tolist() == [False, True, False, False]


def test_decision_points_and_steps():
    assert next_decision_point(0.0) == pytest.approx(1.0)
    assert next_decision_point(0.5) == pytest.approx(1.0)
    assert next_decision_point(1.0) == pytest.approx(2.0)
    assert layer_durations(2.5).tolist() == pytest.approx([0.5, 1, 1, 1, 1])
    dts, layer = layer_steps(layer_durations(2.5), 0.2)
    assert dts[:3].tolist() == pytest.approx([0.1, 0.2, 0.2])  # remainder first
    assert len(dts) == 23 and dts.sum() == pytest.approx(4.5)
    dts, layer = layer_steps(layer_durations(3.0), 0.2)
    assert len(dts) == 25 and layer.tolist() == [i for i in range(5) for _ in range(5)]


def test_ongoing_action_from_previous_plan():
    assert ongoing_action(None, 0.5).lat == KEEP
    mem = PlanMemory(lat=(KEEP, LEFT, LEFT, LEFT, LEFT), lon=0, starts=(0.5, 1.0, 2.0, 3.0, 4.0))
    assert ongoing_action(mem, 0.5).lat == KEEP
    o = ongoing_action(mem, 1.0)  # boundary belongs to the later layer
    assert o.lat == LEFT and o.remaining == pytest.approx(1.0)
    assert ongoing_action(mem, 1.5).remaining == pytest.approx(0.5)
    assert ongoing_action(mem, 9.0).lat == KEEP  # stale plan
