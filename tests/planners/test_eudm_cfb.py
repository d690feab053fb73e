"""CFB: belief, preliminary safety assessment and scenario construction."""

import numpy as np

from epsilon_gym.planners.eudm import EudmConfig, cfb
from epsilon_gym.planners.eudm.key_vehicles import select_key_vehicles
from epsilon_gym.planners.eudm.perception import perceive
from epsilon_gym.testing import make_scene
from epsilon_gym.traffic.state import KEEP, LEFT, RIGHT


def _setup(agents, **kw):
    scene = make_scene(agents, **kw)
    c = EudmConfig()
    p = perceive(scene, c)
    probs = cfb.soft_intentions(p, scene.position_std, c)
    key = select_key_vehicles(scene, p, c, probs)
    return scene, c, p, probs, key


def test_belief_follows_the_rule_softly():
    scene, c, p, probs, _ = _setup([
        dict(lane=0, ds=20, speed=25, d=-0.6, d_dot=-0.8),  # drifting right (toward lane 1)
        dict(lane=2, ds=20, speed=25, d=0.6, d_dot=0.8),    # drifting left
        dict(lane=1, ds=40, speed=25),                       # lane keeping
        dict(lane=0, ds=-30, speed=25, d=0.0, d_dot=-0.2),   # slow early drift
    ])
    assert np.argmax(probs[0]) == RIGHT and probs[0, RIGHT] > 0.9
    assert np.argmax(probs[1]) == LEFT and probs[1, LEFT] > 0.9
    assert probs[2, KEEP] > 0.95
    # the hard rule says LK; noise-free, a lane keeper never drifts away at 0.2 m/s, so the
    # belief flags it; with 0.01 rad heading noise reported (0.25 m/s of d_dot) the same
    # reading is within noise and the belief stays near the prior
    assert probs[3, RIGHT] > 0.5
    noisy = _setup([dict(lane=0, ds=-30, speed=25, d=0.0, d_dot=-0.2)], heading_std=0.01)[3]
    assert noisy[0, RIGHT] < 0.1
    assert cfb.rule_intentions(p, c).tolist() == [RIGHT, LEFT, KEEP, KEEP]
    np.testing.assert_allclose(probs.sum(axis=1), 1.0)
    assert probs[0, LEFT] == 0.0  # lane 0 has no left neighbour


def test_noise_spreads_probability():
    agents = [dict(lane=0, ds=20, speed=25, d=-0.3, d_dot=-0.5)]
    sharp = _setup(agents)[3][0, RIGHT]
    noisy = _setup(agents, position_std=0.5)[3][0, RIGHT]
    far = _setup([dict(lane=0, ds=20, speed=25, d=-0.9, d_dot=-0.9)], position_std=0.5)[3][0, RIGHT]
    assert noisy > sharp or abs(noisy - 0.5) < abs(sharp - 0.5)
    assert far > 0.5


def test_cfb_selects_the_drifting_vehicle_and_ignores_far_lane_keeper():
    scene, c, p, probs, key = _setup([
        dict(lane=0, ds=15, speed=24, d=0.0, d_dot=-0.1, id=5),  # left lane, starting to drift in
        dict(lane=2, ds=120, speed=26, id=8),                       # far, lane keeping
    ], ego_lane=1)
    assert set(scene.ids[key]) == {5, 8}
    kp = probs[key]
    a = cfb.assess(scene, p, key, kp, c)
    risky = scene.ids[key][a.risk > 0]
    assert risky.tolist() == [5]
    intents, prob = cfb.scenarios(kp, a, c)
    assert len(prob) == 2 and abs(prob.sum() - 1) < 1e-9 and prob[0] >= prob[1]
    i5, i8 = list(scene.ids[key]).index(5), list(scene.ids[key]).index(8)
    assert {int(x) for x in intents[:, i5]} == {KEEP, RIGHT}
    assert set(intents[:, i8]) == {KEEP}  # never branched
    # a clear drift (0.8 m/s toward the ego lane) is believed outright: one cut-in scenario
    scene, c, p, probs, key = _setup([dict(lane=0, ds=15, speed=24, d=-0.2, d_dot=-0.8, id=5),
                                      dict(lane=2, ds=120, speed=26, id=8)], ego_lane=1)
    intents, prob = cfb.scenarios(probs[key], cfb.assess(scene, p, key, probs[key], c), c)
    assert intents[0, list(scene.ids[key]).index(5)] == RIGHT


def test_scenario_count_is_bounded():
    agents = [dict(lane=ln, ds=ds, speed=24, d=0.2 * s, d_dot=0.5 * s)
              for ln, ds, s in ((0, 10, -1), (2, 12, 1), (0, -12, -1), (2, -15, 1), (0, 30, -1))]
    scene, c, p, probs, key = _setup(agents, ego_lane=1)
    intents, prob = cfb.scenarios(probs[key], cfb.assess(scene, p, key, probs[key], c), c)
    assert 1 <= len(prob) <= c.cfb.max_scenarios
    branched = (intents != intents[0]).any(axis=0).sum()
    assert branched <= c.cfb.max_risky


def test_policy_value_penalises_the_worst_likely_branch():
    c = EudmConfig()
    total = np.array([[10.0, 12.0], [100.0, 12.0]])  # sequence 0 is bad in scenario 1
    safety = np.array([[0.0, 0.0], [90.0, 0.0]])
    v = cfb.policy_value(total, safety, np.array([0.7, 0.3]), c)
    assert v[0] > 0.7 * 10 + 0.3 * 100  # more than the average
    assert np.isclose(v[1], 12.0)
    # an unlikely branch (< cfb_risk_prob) only counts in expectation
    v2 = cfb.policy_value(total, safety, np.array([0.95, 0.05]), c)
    assert np.isclose(v2[0], 0.95 * 10 + 0.05 * 100)


def test_tracked_belief_rises_fast_and_fades_with_evidence():
    c = EudmConfig()
    belief = cfb.IntentionBelief(c)
    s1 = make_scene([dict(lane=0, ds=20, speed=25, d=-0.6, d_dot=-1.0)], time=0.0)
    s2 = make_scene([dict(lane=0, ds=20, speed=25)], time=0.5)
    p1 = belief.update(s1, perceive(s1, c))
    p2 = belief.update(s2, perceive(s2, c))
    fresh = cfb.soft_intentions(perceive(s2, c), 0.0, c)
    assert p1[0, RIGHT] > 0.9
    assert fresh[0, RIGHT] < p2[0, RIGHT] < p1[0, RIGHT]  # memory of the cue, fading


def test_noise_alone_does_not_raise_a_lane_keepers_belief():
    c = EudmConfig.from_dict({"cfb": {"heading_std": 0.02}})
    rng = np.random.default_rng(0)
    belief = cfb.IntentionBelief(c)
    worst = 0.0
    for k in range(20):  # a lane keeper seen through 0.3 m / 0.02 rad noise
        agents = [dict(lane=0, ds=20 + 12.5 * k, speed=25, d=rng.normal(0, 0.3),
                       d_dot=25 * rng.normal(0, 0.02))]
        s = make_scene(agents, time=0.5 * k, ego_s=500 + 12.5 * k, position_std=0.3)
        post = belief.update(s, perceive(s, c))
        worst = max(worst, post[0, RIGHT])
    assert worst < 0.5
