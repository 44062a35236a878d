"""The trainer (training/train.py, rollout.py, ppo.py): GAE over uneven decision intervals against
hand-computed values, the PPO loss and clip fraction on a constructed batch, masked heads (never an
invalid action, joint log-prob = sum of the applicable heads, the same as the agents' own
`select`), sequences cut at resets with the right stored states, checkpoint -> resume gives the
same next update, kickstarting (feasible teacher labels; the learner comes to its actions), and
the export (TorchScript == eager over >= 1000 steps, runnable as hmappo=DIR).
The learning test is in tests/test_train_learning.py."""

import csv
import json
import math

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from firefight.evaluation.methods import make_method  # noqa: E402
from firefight.levels.agent import Turn, select  # noqa: E402
from firefight.levels.config import load_levels  # noqa: E402
from firefight.levels.obs_spec import level_specs  # noqa: E402
from simkit import scenario as user_scenario  # noqa: E402
from firefight.training.config import TrainConfigError, from_dict, load_config, parse_overrides, to_dict  # noqa: E402
from firefight.training.export import export_run  # noqa: E402
from firefight.training.ppo import Heads, chunk_positions, gae, normalise_advantages, ppo_policy_loss  # noqa: E402
from firefight.training.models import build_models, levels_for, scenario_for  # noqa: E402
from firefight.training.rollout import Collector  # noqa: E402
from firefight.training.train import make_sequences, train  # noqa: E402
from uav_node import ua as UA  # noqa: E402

torch.set_num_threads(1)
SPECS = level_specs(load_levels(), "static")
CAPS = load_levels().capacities_for("static")


def tiny_config(tmp_path=None, **over):
    """smoke.yaml, smaller still: a few seconds per update on one thread."""
    base = to_dict(load_config("training/configs/smoke.yaml"))
    base.update({"num_envs": 2, "rollout_steps": 40, "total_updates": 2, "torch_threads": 1, "seq_len": 5,
                 "validation": {"seeds": [10000, 10001], "every_updates": 100, "max_steps": 60},
                 "actor": {"hidden": 16, "layers": 1, "fc": [16, 8], "channels": 4, "vector_hidden": 8},
                 "critic": {"hidden": 16, "layers": 1, "fc": [16, 8, 8]}})
    if tmp_path is not None:  # short episodes, so a rollout crosses episode ends
        sc = tmp_path / "short.yaml"
        sc.write_text("extends: scale-small\nname: short\ntime:\n  step_limit_min: 3\n")
        base["scenario_file"] = str(sc)
    base.update(over)
    return from_dict(base)


# ---------------------------------------------------------------------------------- GAE
def test_gae_over_uneven_intervals_matches_hand_computed_values():
    g, lam = 0.9, 0.8
    # track A: decisions 1, 2 and 3 steps apart, the last one ends the episode (terminated)
    # track B: 6 then 4 steps, cut by the time limit and bootstrapped with V = 2.0
    reward = [1.0, 2.0, 3.0, 0.5, -1.0]
    elapsed = [1, 2, 3, 6, 4]
    value = [0.5, 1.0, 1.5, 1.0, 2.0]
    next_value = [1.0, 1.5, 0.0, 2.0, 2.0]
    terminated = [False, False, True, False, False]
    continues = [True, True, False, True, False]
    adv, ret = gae(reward, elapsed, value, next_value, terminated, continues, g, lam)
    # by hand: delta = r + g^k (1 - term) V' - V;  A = delta + g^k lam cont A'
    a2 = 3.0 - 1.5                                        # 1.5
    a1 = (2.0 + 0.81 * 1.5 - 1.0) + 0.81 * 0.8 * a2        # 2.215 + 0.972 = 3.187
    a0 = (1.0 + 0.9 * 1.0 - 0.5) + 0.9 * 0.8 * a1          # 1.4 + 2.29464 = 3.69464
    b1 = -1.0 + 0.9 ** 4 * 2.0 - 2.0                       # -1.6878
    b0 = (0.5 + 0.9 ** 6 * 2.0 - 1.0) + 0.9 ** 6 * 0.8 * b1  # 0.562882 - 0.717573 = -0.154691
    assert adv == pytest.approx([3.69464, 3.187, 1.5, -0.1546909, -1.6878], abs=1e-6)
    assert adv == pytest.approx([a0, a1, a2, b0, b1])
    assert ret == pytest.approx(np.array([a0, a1, a2, b0, b1]) + np.array(value))


def test_advantages_are_normalised_over_valid_entries_only():
    adv = np.array([[1.0, 3.0, 100.0], [5.0, 0.0, -50.0]])
    valid = np.array([[True, True, False], [True, False, False]])
    out = normalise_advantages(adv, valid)
    assert out[valid].mean() == pytest.approx(0.0) and out[valid].std() == pytest.approx(1.0, rel=1e-6)
    assert (out[~valid] == 0).all()


# ---------------------------------------------------------------------------------- PPO loss
def test_ppo_loss_clip_fraction_and_kl_on_a_constructed_batch():
    ratio = torch.tensor([0.5, 1.0, 1.1, 1.5, 1.5, 3.0])
    adv = torch.tensor([1.0, -1.0, 1.0, -1.0, 1.0, 5.0])
    valid = torch.tensor([1.0, 1.0, 1.0, 1.0, 1.0, 0.0])  # the last is padding: it must not count
    loss, clip_frac, kl = ppo_policy_loss(ratio.log(), torch.zeros(6), adv, valid, clip=0.2)
    # min(r A, clip(r, 0.8, 1.2) A): 0.5, -1, 1.1, -1.5, 1.2 (clipped) -> mean 0.06, loss -0.06
    assert float(loss) == pytest.approx(-0.06, abs=1e-6)
    assert float(clip_frac) == pytest.approx(0.6)  # 0.5, 1.5, 1.5 lie outside [0.8, 1.2]
    by_hand = ((-0.5 - math.log(0.5)) + 0.0 + (0.1 - math.log(1.1)) + 2 * (0.5 - math.log(1.5))) / 5
    assert float(kl) == pytest.approx(by_hand, abs=1e-6)
    # no gradient through the clipped branch (entry 4) or the padding (entry 5); the pessimistic
    # unclipped entries (0 and 3) keep theirs
    logp = ratio.log().clone().requires_grad_(True)
    ppo_policy_loss(logp, torch.zeros(6), adv, valid, 0.2)[0].backward()
    assert logp.grad[4] == 0 and logp.grad[5] == 0
    assert float(logp.grad[0]) == pytest.approx(-0.5 / 5) and float(logp.grad[3]) == pytest.approx(1.5 / 5)


# ---------------------------------------------------------------------------------- heads
def _random_masks(level, n, rng):
    spec = SPECS[level]
    mask = rng.random((n, spec["outputs"])) < 0.5
    heads = Heads(level, spec["heads"])
    start = 0
    for k, size in enumerate(heads.sizes):
        block = mask[:, start:start + size]
        empty = ~block.any(1)
        if level != "cca" or k % 2 == 0:  # BA and UA heads always offer something; some CCA slots empty
            block[empty, rng.integers(0, size, empty.sum())] = True
        else:
            block[rng.random(n) < 0.5] = False
        start += size
    return mask


@pytest.mark.parametrize("level", ["cca", "ba", "ua"])
def test_masked_heads_never_sample_invalid_and_joint_log_prob_is_the_sum_of_applicable_heads(level):
    rng = np.random.default_rng(3)
    heads = Heads(level, SPECS[level]["heads"])
    n = 3000
    mask = _random_masks(level, n, rng)
    logits = torch.from_numpy(rng.normal(size=mask.shape).astype(np.float32) * 3)
    actions, joint = heads.sample(logits, torch.from_numpy(mask), generator=torch.Generator().manual_seed(0))
    a = actions.numpy()
    start = 0
    expected = np.zeros(n)
    for k, size in enumerate(heads.sizes):
        block, z = mask[:, start:start + size], logits.numpy()[:, start:start + size].astype(np.float64)
        applies = block.any(1)
        if level == "ua" and k == 1:
            applies &= a[:, 0] == 0  # the source head only with goto_water
        assert (a[~applies, k] == -1).all()
        picked = a[applies, k]
        assert block[applies][np.arange(applies.sum()), picked].all(), "an invalid action was sampled"
        with np.errstate(invalid="ignore"):  # empty CCA slots: all -inf, never read
            zm = np.where(block, z, -np.inf)
            logp = zm - zm.max(1, keepdims=True)
            logp = logp - np.log(np.exp(logp).sum(1, keepdims=True))
        expected[applies] += logp[applies][np.arange(applies.sum()), picked]
        start += size
    assert joint.numpy() == pytest.approx(expected, abs=1e-4)
    # scoring the stored actions gives the same joint log-probability
    again, entropy = heads.log_prob_entropy(logits, torch.from_numpy(mask), actions)
    assert torch.allclose(again, joint, atol=1e-5) and (entropy >= -1e-6).all()
    # argmax equals the agents' own masked selection (firefight/levels/agent.py::select), action and log-prob
    greedy, glogp = heads.sample(logits[:50], torch.from_numpy(mask[:50]), greedy=True)
    for r in range(50):
        turn = Turn(level, 0, np.zeros(1), mask[r], not mask[r].any())
        if turn.null:
            continue
        action, lp = select(turn, logits[r].numpy(), CAPS, None)
        want = np.asarray(action).reshape(-1)
        got = greedy[r].numpy()
        if level == "ua" and want[0] != 0:
            got, want = got[:1], want[:1]
        assert np.array_equal(np.where(got < 0, -1, got), want) and glogp[r].item() == pytest.approx(lp, abs=1e-4)


# ---------------------------------------------------------------------------------- sequences
def test_chunk_positions_cut_at_track_changes_and_flagged_starts():
    track = np.array([0, 0, 0, 0, 0, 1, 1, 1])
    starts = np.array([1, 0, 0, 1, 0, 0, 0, 1], bool)  # track 1's first entry starts a chunk unflagged
    chunk, pos = chunk_positions(track, starts)
    assert chunk.tolist() == [0, 0, 0, 1, 1, 2, 2, 3] and pos.tolist() == [0, 1, 2, 0, 1, 0, 1, 0]


def test_a_rollout_is_cut_into_sequences_aligned_with_episode_resets(tmp_path):
    cfg = tiny_config(tmp_path, rollout_steps=60)  # 18-step episodes: every env resets in the rollout
    levels = levels_for(cfg)
    sc = scenario_for(cfg)
    torch.manual_seed(0)
    models = build_models(cfg, levels, sc)
    collector = Collector(cfg, levels, sc, models)
    transitions, table, stats = collector.collect(models)
    table = torch.from_numpy(table)
    assert stats["episodes"] >= cfg.num_envs
    for level in ("cca", "ba", "ua"):
        tr, m = transitions[level], models[level]
        assert tr["closed"].all(), "every transition is closed (next decision, episode end or rollout end)"
        seq = make_sequences(tr, cfg, m, None)
        valid = seq.valid
        assert valid.sum() == len(tr["env"]) and valid.shape[1] == cfg.seq_len
        # an episode's first decision only ever opens a sequence, and its stored state is the reset state
        assert not seq.episode_first[:, 1:].any()
        opens = seq.episode_first[:, 0]
        assert opens.sum() > 0 and (seq.actor_h[torch.from_numpy(opens)] == 0).all()
        # valid entries are a prefix of each sequence
        assert (np.diff(valid.astype(int), axis=1) <= 0).all()
        # each entry's advantage and return are its own: return - advantage = the value it stored
        assert np.allclose((seq.returns - seq.adv_raw)[valid], seq.value_old[valid])
        # replaying each sequence from its stored state reproduces the collected log-probabilities
        obs, mask = torch.from_numpy(seq.obs), torch.from_numpy(seq.mask)
        with torch.no_grad():
            logits, _ = m.run_actors(m.actors, obs, mask, (seq.actor_h, seq.actor_c), torch.from_numpy(seq.agent))
            logp, _ = m.heads.log_prob_entropy(logits, mask, torch.from_numpy(seq.action))
        assert np.allclose(logp.numpy()[valid], seq.logp_old[valid], atol=1e-5)
        # every decision has its value target at its own critic step, in one critic track per environment
        target = seq.critic_valid
        assert target.sum() == len(tr["env"]) and target.shape[1:] == (cfg.seq_len, m.n_agents)
        stepped = target.any(2)
        assert (np.diff(stepped.astype(int), axis=1) <= 0).all()
        assert stepped.sum() == len(tr["critic"]["env"]) <= cfg.rollout_steps * cfg.num_envs
        # replaying the critic tracks from their stored states reproduces the values collected
        with torch.no_grad():
            values, _ = m.run_critics(table[seq.critic_table_index], (seq.critic_h, seq.critic_c))
        assert np.allclose(values.numpy()[target], seq.critic_value_old[target], atol=1e-5)


def test_a_rule_level_plays_its_rule_in_collection_whatever_its_weights(tmp_path):
    """With `rule_levels: [ua]` the rollout is the same whatever the UA network holds (the rule
    plays, and the UAs store nothing); with the UA network playing, other weights change it."""
    from firefight.policies import ScriptedPolicy

    def rollout(ua_seed, rule: bool):
        cfg = tiny_config(tmp_path, rule_levels=["ua"] if rule else [])
        levels, sc = levels_for(cfg), scenario_for(cfg)
        torch.manual_seed(0)
        models = build_models(cfg, levels, sc)
        torch.manual_seed(ua_seed)
        models["ua"] = build_models(cfg, levels, sc)["ua"]
        with torch.no_grad():  # decisive logits (the initial head's are near uniform) in the policy that collects
            for actor in models["ua"].behaviour:
                actor.head.weight.normal_(std=10.0)
        rules = {"ua": ScriptedPolicy("ua", levels.capacities_for(sc.name))} if rule else None
        transitions, table, stats = Collector(cfg, levels, sc, models).collect(models, rules=rules)
        return transitions, table, stats

    a, table_a, stats_a = rollout(1, rule=True)
    b, table_b, stats_b = rollout(2, rule=True)
    assert "ua" not in a and np.array_equal(table_a, table_b) and stats_a["J"] == stats_b["J"]
    assert np.array_equal(a["ba"]["action"], b["ba"]["action"])
    _, table_c, _ = rollout(1, rule=False)
    _, table_d, _ = rollout(2, rule=False)
    assert not np.array_equal(table_c, table_d)


# ---------------------------------------------------------------------------------- kickstarting
def test_the_scripted_teachers_actions_are_feasible_and_its_own_greedy_picks(tmp_path):
    """Every level's teacher label, on real observations, is a feasible action on every head it
    fills, the head's pick of the scripted logits, and -1 on the UA source head unless the macro
    goes to water."""
    from firefight.policies import ScriptedPolicy
    cfg = tiny_config(tmp_path, rollout_steps=30, kickstart_coef=1.0, kickstart_updates=1)
    levels, sc = levels_for(cfg), scenario_for(cfg)
    models = build_models(cfg, levels, sc)
    caps = levels.capacities_for(sc.name)
    teachers = {lv: ScriptedPolicy(lv, caps) for lv in models}
    transitions, _, _ = Collector(cfg, levels, sc, models).collect(models, teachers)
    for level, tr in transitions.items():
        heads, teacher, mask = models[level].heads, tr["teacher"], torch.from_numpy(tr["mask"])
        logits = torch.from_numpy(teachers[level](tr["obs"], tr["mask"], None)[0])
        greedy, _ = heads.sample(logits, mask, greedy=True)
        head_mask = mask[..., heads.index] & ~heads.pad
        filled = teacher >= 0
        assert filled.any(-1).mean() > 0.5, level  # the rule acts at most decisions
        picked = head_mask.gather(-1, torch.from_numpy(teacher).clamp(min=0)[..., None])[..., 0].numpy()
        assert picked[filled].all(), f"{level}: a teacher action the mask forbids"
        assert (teacher[filled] == greedy.numpy()[filled]).all(), level
        if level == "ua":
            assert ((teacher[:, 1] >= 0) <= (teacher[:, 0] == UA.H_GOTO_WATER)).all()
    # without teachers nothing is labelled
    plain, _, _ = Collector(cfg, levels, sc, models).collect(models)
    assert all((tr["teacher"] == -1).all() for tr in plain.values())


def test_kickstarting_brings_the_learner_to_the_teachers_actions(tmp_path):
    """A seeded learning assertion: under the kickstart loss the UAs' argmax comes to match the
    scripted rule on their own states, and the weight falls to 0 on schedule."""
    smoke = load_config("training/configs/smoke.yaml")  # its networks: the tiny ones learn too slowly to show it
    cfg = tiny_config(tmp_path, total_updates=4, num_envs=4, kickstart_coef=1.0, kickstart_updates=4,
                      actor=to_dict(smoke)["actor"], critic=to_dict(smoke)["critic"])
    train(cfg, tmp_path / "run", quiet=True, export=False)
    rows = list(csv.DictReader(open(tmp_path / "run" / "metrics.csv")))
    assert [float(r["kickstart"]) for r in rows] == [1.0, 0.75, 0.5, 0.25]
    agreement = [float(r["ua_teacher_agreement"]) for r in rows]
    loss = [float(r["ua_kickstart_loss"]) for r in rows]
    assert loss[-1] < 0.5 * loss[0] and agreement[-1] > max(0.9, agreement[0]), (agreement, loss)


def test_validation_with_every_level_scripted_plays_the_scripted_method(tmp_path):
    """The diagnosis's "level replaced by its rule" (validate(replace_scripted=...)) is the very
    rule the `scripted` method runs: all three levels replaced give the scripted method's episodes."""
    from firefight.runtime.env import HierarchicalEnv
    from firefight.runtime.runner import run_hierarchy, scripted
    from firefight.training.rollout import validation_episodes
    cfg = tiny_config(tmp_path)
    levels, sc = levels_for(cfg), scenario_for(cfg)
    models = build_models(cfg, levels, sc)
    got = validation_episodes(models, cfg, levels, sc, (), [10000, 10001], replace_scripted=("cca", "ba", "ua"))
    env = HierarchicalEnv(sc, levels)
    want = [run_hierarchy(env, scripted(env.caps), seed).metrics for seed in (10000, 10001)]
    assert [g["J"] for g in got] == pytest.approx([w["J"] for w in want], rel=1e-9)
    assert [g["mission_time_min"] for g in got] == pytest.approx([w["mission_time_min"] for w in want])


def test_entropy_coefficient_follows_its_cosine_or_stays_constant():
    from firefight.training.train import entropy_at
    cfg = tiny_config(total_updates=10, entropy_coef=0.02, entropy_final=0.0)
    assert [entropy_at(cfg, u) for u in (0, 5, 10, 12)] == pytest.approx([0.02, 0.01, 0.0, 0.0])
    assert entropy_at(tiny_config(entropy_coef=0.02), 7) == 0.02
    with pytest.raises(TrainConfigError, match="entropy_final"):
        tiny_config(entropy_final=-0.1)


def test_kickstarting_needs_a_schedule_and_the_hierarchy():
    with pytest.raises(TrainConfigError, match="kickstart_updates"):
        tiny_config(kickstart_coef=1.0)
    with pytest.raises(TrainConfigError, match="kickstart_coef"):
        tiny_config(kickstart_coef=-1.0)
    with pytest.raises(TrainConfigError, match="hierarchy hmappo"):
        tiny_config(kickstart_coef=1.0, kickstart_updates=5, hierarchy="flat_mappo")


# ---------------------------------------------------------------------------------- checkpoints
def test_checkpoint_then_resume_gives_the_same_next_update(tmp_path):
    cfg = tiny_config(tmp_path, total_updates=2, checkpoint_every=1)
    train(cfg, tmp_path / "straight", quiet=True, export=False)
    train(cfg, tmp_path / "resumed", quiet=True, export=False, stop_after=1)
    train(cfg, tmp_path / "resumed", resume=True, quiet=True, export=False)
    a = torch.load(tmp_path / "straight" / "checkpoint.pt", weights_only=False)
    b = torch.load(tmp_path / "resumed" / "checkpoint.pt", weights_only=False)
    assert a["update"] == b["update"] == 2
    for level in ("cca", "ba", "ua"):
        for part in ("actors", "critics", "behaviour"):
            for k, v in a["models"][level][part].items():
                assert torch.equal(v, b["models"][level][part][k]), (level, part, k)
    rows_a = (tmp_path / "straight" / "metrics.csv").read_text().splitlines()
    rows_b = (tmp_path / "resumed" / "metrics.csv").read_text().splitlines()
    assert len(rows_a) == len(rows_b) == 3
    col = rows_a[0].split(",").index("ua_policy_loss")
    assert rows_a[2].split(",")[col] == rows_b[2].split(",")[col]


def test_a_checkpoint_from_before_the_collector_moved_resumes_exactly(tmp_path, monkeypatch):
    """`Collector` moved from training/train.py to training/rollout.py: a checkpoint written before
    pickled it as __main__.Collector (train.py run as a script) or firefight.training.train.Collector;
    resuming one maps the name and continues exactly."""
    import pickle
    import sys
    cfg = tiny_config(tmp_path, total_updates=2, checkpoint_every=1)
    train(cfg, tmp_path / "straight", quiet=True, export=False)
    train(cfg, tmp_path / "old", quiet=True, export=False, stop_after=1)
    path = tmp_path / "old" / "checkpoint.pt"
    ck = torch.load(path, weights_only=False)
    collector = pickle.loads(ck["workers"][0]["collector"])
    with monkeypatch.context() as m:  # pickled as the script's own class, as `python training/train.py` did
        m.setattr(Collector, "__module__", "__main__")
        m.setattr(sys.modules["__main__"], "Collector", Collector, raising=False)
        old = pickle.dumps(collector)
    assert b"__main__" in old
    with pytest.raises(AttributeError, match="Collector"):
        pickle.loads(old)  # a plain unpickler no longer finds it
    ck["workers"][0]["collector"] = old
    torch.save(ck, path)
    train(cfg, tmp_path / "old", resume=True, quiet=True, export=False)
    a = torch.load(tmp_path / "straight" / "checkpoint.pt", weights_only=False)["models"]["ua"]["actors"]
    b = torch.load(path, weights_only=False)["models"]["ua"]["actors"]
    assert all(torch.equal(a[k], b[k]) for k in a)


def test_a_checkpoint_names_its_classes_by_the_old_layout_and_they_are_found():
    """A checkpoint written before the layers moved under `firefight.` pickles its classes by their
    modules then (hierarchy.*, training.*, evaluation.*, baselines.*); each maps to where it is now.
    (A real checkpoint of that layout resumed to the same weights as the old code: docs/journal.md.)"""
    import importlib

    from firefight.training.train import _module_now
    old = {"hierarchy.vec_env": "firefight.runtime.vec_env", "hierarchy.config": "firefight.levels.config",
           "hierarchy.centralised": "firefight.runtime.centralised", "hierarchy.slots": "firefight.levels.slots",
           "training.policy_folder": "firefight.policies", "training.networks": "firefight.training.networks",
           "baselines.reference": "firefight.baselines.reference", "sim_node.core": "sim_node.core"}
    for module, now in old.items():
        assert _module_now(module) == now
        importlib.import_module(now)


def test_config_errors_name_the_field():
    with pytest.raises(TrainConfigError, match="old_policy"):
        tiny_config(old_policy="sometimes")
    with pytest.raises(TrainConfigError, match="num_minibatchs"):
        tiny_config(num_minibatchs=3)
    with pytest.raises(TrainConfigError, match="validation.seeds"):
        tiny_config(validation={"seeds": [0, 19]})  # evaluation seeds are never validation seeds
    with pytest.raises(TrainConfigError, match="rule_levels"):
        tiny_config(rule_levels=["uav"])
    with pytest.raises(TrainConfigError, match="rule_levels.*nothing would be trained"):
        tiny_config(rule_levels=["cca", "ba", "ua"])


def test_set_overrides_read_yaml_and_name_a_malformed_item():
    assert parse_overrides(["lr_actor=3e-3", "workers=2", "actor={hidden: 64}", "reward_clip={}"]) == {
        "lr_actor": 0.003, "workers": 2, "actor": {"hidden": 64}, "reward_clip": {}}
    assert load_config("smoke.yaml", **parse_overrides(["actor={hidden: 64}"])).actor.layers == 1  # key by key
    with pytest.raises(TrainConfigError, match="'lr_actor 3e-3'.*FIELD=YAML"):
        parse_overrides(["lr_actor 3e-3"])


# ---------------------------------------------------------------------------------- export
def test_export_equals_eager_over_1000_steps_and_runs_as_hmappo(tmp_path):
    cfg = tiny_config(tmp_path=None, suite="scale-small", total_updates=1)
    run = tmp_path / "run"
    train(cfg, run, quiet=True, export=False)
    meta = export_run(run, tmp_path / "policy", check_steps=1000)
    check = meta["export_check"]
    assert check["sim_steps"] >= 1000 and check["max_prob_diff"] < 1e-5
    assert check["decisions"]["ua"] >= 1000 and check["decisions"]["cca"] > 0 and check["decisions"]["ba"] > 0
    on_disk = json.loads((tmp_path / "policy" / "policy.json").read_text())
    assert on_disk["config"]["name"] == "smoke" and on_disk["commit"] and on_disk["levels"]["ua"]["files"]
    module = torch.jit.load(str(tmp_path / "policy" / "ua_0.pt"))  # nothing but torch needed
    logits, state = module(torch.zeros(1, 29), torch.ones(1, 10, dtype=torch.bool), module.initial_state(1))
    assert logits.shape == (1, 10)
    from sim_node.scenario import load_scenario
    method = make_method(f"hmappo={tmp_path / 'policy'}", load_scenario("scale-small"))
    result = method.run(10000)
    assert result.metrics["method"] == "hmappo" and result.metrics["steps"] > 0
