"""Every variant config (ablations A3-A5, soft old-policy update, shared actor with ids, scale-large)
trains one tiny update and exports on the same code path, and is the variant it says."""

import pytest

torch = pytest.importorskip("torch")

from firefight.training.config import from_dict, load_config, to_dict  # noqa: E402
from firefight.training.export import export_run  # noqa: E402
from firefight.training.models import build_models, levels_for, scenario_for  # noqa: E402
from firefight.training.train import train  # noqa: E402

torch.set_num_threads(1)
TINY = {"num_envs": 2, "workers": 1, "rollout_steps": 20, "total_updates": 1, "torch_threads": 1, "seq_len": 5,
        "validation": {"seeds": [10000, 10001], "every_updates": 100, "max_steps": 30},
        "actor": {"hidden": 16, "layers": 1, "fc": [16, 8], "channels": 4, "vector_hidden": 8},
        "critic": {"hidden": 16, "layers": 1, "fc": [16, 8, 8]}}


def tiny(name):
    raw = to_dict(load_config(f"training/configs/{name}.yaml"))
    for k, v in TINY.items():
        raw[k] = {**raw[k], **v} if isinstance(v, dict) else v
    if name == "hmappo_large":  # 20 UAVs, 30 hotspots with K-means: one environment is enough
        raw["num_envs"] = 1
    return from_dict(raw)


@pytest.mark.parametrize("name", ["a3_mlp", "a4_independent_critics", "a5_alpha0", "hmappo_soft", "hmappo_shared",
                                  "hmappo_large"])
def test_a_variant_trains_and_exports_on_the_same_code_path(name, tmp_path):
    cfg = tiny(name)
    levels, sc = levels_for(cfg), scenario_for(cfg)
    models = build_models(cfg, levels, sc)
    ua = models["ua"]
    if name == "a3_mlp":
        assert ua.actors[0].core == "mlp" and not hasattr(ua.actors[0], "lstm") and ua.critics[0].core == "mlp"
    if name == "a4_independent_critics":
        assert len(ua.critics) == sc.n_uavs and len(models["ba"].critics) == sc.n_bases
    if name == "a5_alpha0":
        assert levels.rewards.ba.alpha == 0.0
    if name == "hmappo_shared":
        assert len(ua.actors) == 1 and ua.actors[0].agent_embedding is not None
    if name == "hmappo_large":
        caps = levels.capacities_for(sc.name)
        assert (caps.cca_obs, caps.critic, sc.n_bases, sc.n_uavs) == (271, 641, 5, 20)
    result = train(cfg, tmp_path / "run", quiet=True, export=False)
    assert result["last"]["ua_samples"] > 0 and result["last"]["ba_samples"] > 0
    before = torch.load(tmp_path / "run" / "checkpoint.pt", weights_only=False)
    if name == "hmappo_soft":  # theta_old moved by tau of the step: neither the old nor the new weights
        new, old = before["models"]["ua"]["actors"], before["models"]["ua"]["behaviour"]
        k = next(k for k in new if k.endswith("head.weight"))
        assert not torch.equal(new[k], old[k])
    meta = export_run(tmp_path / "run", tmp_path / "policy", check_steps=40)
    assert meta["export_check"]["max_prob_diff"] < 1e-5


def test_flat_mappo_trains_exports_and_runs_as_flat_mappo_dir(tmp_path):
    """Ablation A2 on the trainer's code path: ten UAV agents with the 84 features and the Discrete(13)
    head, one shared critic on the global state and last actions (+ the id); exported to a flat
    policy folder that `flat_mappo=DIR` runs through the simulator like any method."""
    from firefight.evaluation.methods import make_method
    from firefight.runtime.flat_env import flat_critic_size

    cfg = tiny("flat_mappo")
    levels, sc = levels_for(cfg), scenario_for(cfg)
    models = build_models(cfg, levels, sc)
    assert list(models) == ["flat"]
    flat = models["flat"]
    caps = levels.capacities_for(sc.name)
    assert flat.n_agents == sc.n_uavs == 10 and len(flat.actors) == 10 and len(flat.critics) == 1
    assert flat.heads.sizes == [13] and caps.flat_obs == 84
    # the trunk on the global 165 + 10 x 13 last actions, a value per agent through its id
    assert flat.critics[0].encoder[0].in_features == flat_critic_size(caps)
    assert flat.critics[0].agent_embedding.num_embeddings == sc.n_uavs
    result = train(cfg, tmp_path / "run", quiet=True, export=False)
    assert result["last"]["flat_samples"] > 0
    meta = export_run(tmp_path / "run", tmp_path / "policy", check_steps=40)
    assert list(meta["levels"]) == ["flat"] and meta["export_check"]["max_prob_diff"] < 1e-5
    assert meta["config"]["hierarchy"] == "flat_mappo"
    a = make_method(f"flat_mappo={tmp_path / 'policy'}", sc).run(3).metrics
    b = make_method(f"flat_mappo={tmp_path / 'policy'}", sc).run(3).metrics
    assert a["trajectory_sha256"] == b["trajectory_sha256"] and a["method"] == "flat_mappo"


def test_rule_levels_play_the_scripted_rule_are_never_trained_and_export_as_the_rule(tmp_path):
    """`rule_levels: [ua]` (hmappo_rule_ua.yaml): the UAs play the scripted rule and store no
    transitions, their weights stay the initial ones, and the exported folder names the rule with no
    UA file; `hmappo=DIR` then plays the rule for every UA and TorchScript for the levels above."""
    from firefight.evaluation.methods import make_method
    from firefight.policies import ScriptedPolicy
    from firefight.policies import TorchScriptPolicy, load_policy_folder

    cfg = tiny("hmappo_rule_ua")
    levels, sc = levels_for(cfg), scenario_for(cfg)
    torch.manual_seed(cfg.seed)  # as train() seeds the initial weights
    initial = build_models(cfg, levels, sc)["ua"].actors.state_dict()
    result = train(cfg, tmp_path / "run", quiet=True, export=False)
    last = result["last"]
    assert "ua_samples" not in last and last["ba_samples"] > 0 and last["cca_samples"] > 0
    trained = torch.load(tmp_path / "run" / "checkpoint.pt", weights_only=False)["models"]
    assert all(torch.equal(trained["ua"]["actors"][k], v) for k, v in initial.items())
    meta = export_run(tmp_path / "run", tmp_path / "policy", check_steps=40)
    assert meta["levels"]["ua"]["actors"] == "rule" and meta["levels"]["ua"]["rule"] == "scripted"
    assert not list((tmp_path / "policy").glob("ua*.pt"))
    assert meta["export_check"]["decisions"]["ua"] == 0 < meta["export_check"]["decisions"]["ba"]
    folder = load_policy_folder(tmp_path / "policy", levels, sc.name)
    assert isinstance(folder.policy("ua", 3), ScriptedPolicy) and isinstance(folder.policy("ba", 0), TorchScriptPolicy)
    a = make_method(f"hmappo={tmp_path / 'policy'}", sc).run(10000).metrics
    b = make_method(f"hmappo={tmp_path / 'policy'}", sc).run(10000).metrics
    assert a["trajectory_sha256"] == b["trajectory_sha256"] and a["J"] == a["J"]
