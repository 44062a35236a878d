"""E_t: each cause fires exactly once per occurrence (fuel and spread rate once per crossing)."""


from sim_node import core as C
from sim_node import rng
from simkit import STEP_KM, layout, sim_on, step, tiny


def _causes_per_step(sim, n_steps, commands=()):
    fired = []
    for t in range(n_steps):
        c = commands[t] if t < len(commands) else ()
        step(sim, *c)
        fired.append(sim.event_causes())
    return fired


def test_new_hotspot_event_only_for_arrivals_above_3000(tmp_path):
    sc = tiny(tmp_path, n_hot=4)
    lay = layout(sc, [[0, 0]], [[30, 0]], [[40, 0], [41, 0], [42, 0], [43, 0]],
                 [2500.0, 3500.0, 2900.0, 3001.0], appear=[0, 5, 8, 12])
    sim = sim_on(sc, lay)
    fired = _causes_per_step(sim, 20)
    steps = [t + 1 for t, f in enumerate(fired) if "new_hotspot" in f]
    assert steps == [5, 12]  # 3500 at step 5 and 3001 at step 12; 2900 at step 8 is regular
    assert sim.ei[0, C.ARRIVALS] == 3
    assert sim.ei[0, C.EV_TOTAL + C.EV_NEW] == 2


def test_failure_event_at_every_scheduled_failure(tmp_path):
    sc = tiny(tmp_path, n_uav=3, uav={"failure_prob_per_10min": 0.3}, time={"step_limit_min": 120})
    lay = layout(sc, [[0, 0]], [[30, 0]], [[40, 0]], [3000.0])
    sim = sim_on(sc, lay, seed=2)
    p_step = sim.params[C.P_FAIL_P]
    expected = [t for t in range(1, 721) if any(rng.uniform(2, rng.STREAM_FAILURE, t, i) < p_step
                                                 for i in range(3))]
    fired = _causes_per_step(sim, 720)
    got = [t + 1 for t, f in enumerate(fired) if "uav_failure" in f]
    assert got == expected and len(got) >= 3
    draws = sum(rng.uniform(2, rng.STREAM_FAILURE, t, i) < p_step for t in range(1, 721) for i in range(3))
    assert sim.ei[0, C.FAILURES] == draws


def test_low_fuel_event_once_per_crossing(tmp_path):
    sc = tiny(tmp_path)
    lay = layout(sc, [[0, 0]], [[20 * STEP_KM, 0]], [[40, 40]], [3000.0])
    sim = sim_on(sc, lay)
    out_and_back = 6 * 2 * 20 * STEP_KM
    sim.uf[0, 0, C.FUEL] = 300 + out_and_back + 1  # just enough: crosses 600 kg on the way
    fired = _causes_per_step(sim, 20, [((C.GOTO_WATER, 0),)])
    assert sum("low_fuel" in f for f in fired) == 1
    below = next(t for t, f in enumerate(fired) if "low_fuel" in f)
    assert all("low_fuel" not in f for f in fired[below + 1:])  # still below 600: no repeat
    fired = _causes_per_step(sim, 22, [(C.RETURN,)])
    assert sim.ui[0, 0, C.AT_BASE] == 1 and sim.uf[0, 0, C.FUEL] == 3000.0  # refuelled: re-armed
    assert sum("low_fuel" in f for f in fired) == 0
    sim.uf[0, 0, C.FUEL] = 300 + out_and_back + 1
    fired = _causes_per_step(sim, 20, [((C.GOTO_WATER, 0),)])
    assert sum("low_fuel" in f for f in fired) == 1  # the second crossing fires again


def test_spread_rate_event_fires_on_each_crossing(tmp_path):
    """Aggregate spread growth > 10% over the last minute, edge-triggered; computed independently
    from the intensity history (no drops or arrivals, so every increase is spread)."""
    sc = tiny(tmp_path, n_hot=3, spread=True, fire={"p_base": 0.3, "growth": 1.03},
              time={"step_limit_min": 40})
    lay = layout(sc, [[0, 0]], [[30, 0]], [[40, 0], [41, 0], [42, 0]], [3000.0, 3000.0, 3000.0])
    sim = sim_on(sc, lay, seed=4)
    agg = [sim.hf[0, :, C.INTENSITY].sum()]
    fired = []
    for _ in range(240):
        step(sim)
        agg.append(sim.hf[0, :, C.INTENSITY].sum())
        fired.append("spread_rate" in sim.event_causes())
    fast = [t >= 6 and agg[t] - agg[t - 6] > 0.10 * agg[t - 6] for t in range(len(agg))]
    expected = [t for t in range(1, len(agg)) if fast[t] and not fast[t - 1]]
    got = [t + 1 for t, f in enumerate(fired) if f]
    assert got == expected
    assert len(got) >= 2  # it crosses more than once, and fires each time


def test_event_flag_is_any_cause(tmp_path):
    sc = tiny(tmp_path, n_hot=2)
    lay = layout(sc, [[0, 0]], [[30, 0]], [[40, 0], [41, 0]], [2500.0, 3500.0], appear=[0, 3])
    sim = sim_on(sc, lay)
    flags = []
    for _ in range(5):
        step(sim)
        flags.append(int(sim.ei[0, C.EVENT_NOW]))
    assert flags == [0, 0, 1, 0, 0]
    assert sim.ei[0, C.EVENT_STEPS] == 1
