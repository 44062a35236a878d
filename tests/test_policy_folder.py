"""The actor networks and policy folders: the exported TorchScript form is the training form's
math, loads with torch.jit.load alone, carries its recurrent state explicitly (batch-first),
masks its heads; folders hold shared or per-agent actors with the metadata a loader checks."""

import json

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from firefight.evaluation.methods import BadMethodValue, make_method  # noqa: E402
from firefight.levels.config import load_levels  # noqa: E402
from firefight.levels.obs_spec import level_specs, obs_spec_hash  # noqa: E402
from sim_node.scenario import load_scenario  # noqa: E402
from simkit import scenario as user_scenario  # noqa: E402
from firefight.training.export import export_random  # noqa: E402
from firefight.training.networks import MASKED, Actor, Critic, export_actor  # noqa: E402
from firefight.policies import PolicyFolderError, load_policy_folder  # noqa: E402

SPECS = level_specs(load_levels(), "static")


@pytest.mark.parametrize("level", ["cca", "ba", "ua"])
def test_the_exported_form_is_the_training_forms_math_with_explicit_state(level, tmp_path):
    spec = SPECS[level]
    torch.manual_seed(1)
    actor = Actor(spec).eval()
    export_actor(actor, tmp_path / "p.pt")
    module = torch.jit.load(str(tmp_path / "p.pt"))  # nothing else needed to load it
    rng = np.random.default_rng(0)
    s_eager, s_script = actor.initial_state(2), module.initial_state(2)
    assert [tuple(x.shape) for x in s_script] == [(2, 2, 256), (2, 2, 256)]  # batch-first (B, layers, hidden)
    obs_seq, mask_seq = [], []
    with torch.inference_mode():
        for _ in range(30):  # carried state
            obs = torch.from_numpy(rng.random((2, spec["obs"]), dtype=np.float32))
            mask = torch.from_numpy(rng.random((2, spec["outputs"])) > 0.3)
            obs_seq.append(obs), mask_seq.append(mask)
            le, s_eager = actor(obs, mask, s_eager)
            ls, s_script = module(obs, mask, s_script)
            assert torch.allclose(le, ls, atol=1e-5)
            assert all(torch.allclose(e, s, atol=1e-5) for e, s in zip(s_eager, s_script))
            assert (ls[~mask] == MASKED).all() and (ls[mask] > MASKED / 2).all()
        # one nn.LSTM call over the sequence (training) gives the same as stepping
        seq, _ = actor.forward_sequence(torch.stack(obs_seq, 1), torch.stack(mask_seq, 1), actor.initial_state(2))
        assert torch.allclose(seq[:, -1], le, atol=1e-5)


@pytest.mark.parametrize("level", ["ba", "ua"])
def test_a_shared_actors_exported_agent_is_its_id_in_the_training_form(level, tmp_path):
    """The id's code is folded into the first LSTM layer's bias, and the UA's encoder into dense
    layers (the BA's is too large to pay): the same function as the training form with that id."""
    torch.manual_seed(2)
    spec = SPECS[level]
    actor = Actor(spec, agents=4).eval()
    module = export_actor(actor, tmp_path / "p.pt", agent=2)
    assert module.encoder.original_name == ("DenseEncoder" if level == "ua" else "Encoder")
    rng = np.random.default_rng(1)
    s_eager, s_script = actor.initial_state(2), module.initial_state(2)
    with torch.inference_mode():
        for _ in range(30):
            obs = torch.from_numpy(rng.random((2, spec["obs"]), dtype=np.float32))
            mask = torch.from_numpy(rng.random((2, spec["outputs"])) > 0.3)
            before = s_eager
            le, s_eager = actor(obs, mask, s_eager, torch.tensor([2, 2]))
            ls, s_script = module(obs, mask, s_script)
            assert torch.allclose(le, ls, atol=1e-5)
            assert all(torch.allclose(e, s, atol=1e-5) for e, s in zip(s_eager, s_script))
        other, _ = actor(obs, mask, before, torch.tensor([0, 0]))
        assert not torch.allclose(other, ls, atol=1e-5)  # another id gives other logits: a lost id would show


@pytest.mark.parametrize("level", ["cca", "ba"])
def test_a_large_encoder_folded_is_the_same_function(level):
    """DenseEncoder on the BA's and CCA's encoders (the export keeps theirs; the fold is general)."""
    from firefight.training.networks import DenseEncoder
    torch.manual_seed(3)
    spec = SPECS[level]
    encoder = Actor(spec).encoder.eval()
    obs = torch.rand(3, spec["obs"])
    with torch.inference_mode():
        assert torch.allclose(DenseEncoder(encoder, spec["obs"])(obs), encoder(obs), atol=1e-5)


def test_the_critic_values_a_sequence_once_for_every_agent():
    critic = Critic(load_levels().capacities_for("static").critic, agents=10)
    with torch.no_grad():
        critic.agent_embedding.weight.normal_()
    x = torch.randn(3, 5, 367)
    values, (h, c) = critic(x, critic.initial_state(3))
    assert values.shape == (3, 5, 10) and h.shape == (3, 2, 512)
    # agent k's value is the head on the trunk's output concatenated with k's one-hot id
    y, _ = critic.trunk(x, critic.initial_state(3))
    first = critic.fc[0]
    concat = torch.nn.Linear(512 + 10, first.out_features)
    with torch.no_grad():
        concat.weight.copy_(torch.cat([first.weight, first.weight @ critic.agent_embedding.weight.T], 1))
        concat.bias.copy_(first.bias)
        one_hot = torch.eye(10)[3].expand(3, 5, 10)
        want = critic.fc[1:](concat(torch.cat([y, one_hot], 2)))[..., 0]
    assert torch.allclose(values[..., 3], want, atol=1e-5)


def test_a_random_folder_has_its_metadata_and_loads_shared_or_per_agent(tmp_path):
    levels = load_levels()
    shared = export_random(tmp_path / "shared", "static", seed=2)
    per_agent = export_random(tmp_path / "each", "static", seed=2, per_agent=True)
    for meta in (shared, per_agent):
        assert meta["format"] == "firefight-policy/1" and meta["obs_spec_hash"] == obs_spec_hash(levels, "static")
        assert meta["capacities"]["hotspots"] == 20 and meta["config"]["kind"] == "random" and meta["commit"]
        assert meta["levels"]["ua"]["heads"] == [["macro", 5], ["source", 5]]
        assert meta["levels"]["cca"]["obs"] == 165 and meta["levels"]["ba"]["outputs"] == 14
    assert json.loads((tmp_path / "each" / "policy.json").read_text())["levels"]["ba"]["files"] == [
        "ba_0.pt", "ba_1.pt", "ba_2.pt"]
    folder = load_policy_folder(tmp_path / "each", levels, "static")
    assert folder.file_for("ua", 7).name == "ua_7.pt"
    assert load_policy_folder(tmp_path / "shared", levels, "static").file_for("ua", 7).name == "ua.pt"
    with pytest.raises(PolicyFolderError, match="3 per-agent actors, no file for agent 3"):
        folder.file_for("ba", 3)
    a, b = folder.policy("ba", 0), folder.policy("ba", 1)  # their own weights
    obs, mask = np.ones((1, 78), np.float32), np.ones((1, 14), bool)
    assert not np.array_equal(a(obs, mask, a.initial_state(1))[0], b(obs, mask, b.initial_state(1))[0])


def test_a_folder_for_another_spec_or_a_missing_file_is_refused(tmp_path):
    levels = load_levels()
    export_random(tmp_path / "large", "scale-large")
    with pytest.raises(PolicyFolderError) as err:
        load_policy_folder(tmp_path / "large", levels, "static")
    assert obs_spec_hash(levels, "scale-large") in str(err.value) and obs_spec_hash(levels, "static") in str(err.value)
    export_random(tmp_path / "p", "static")
    (tmp_path / "p" / "ua.pt").unlink()
    with pytest.raises(PolicyFolderError, match="names ua.pt, which is not there"):
        load_policy_folder(tmp_path / "p", levels, "static")
    meta = json.loads((tmp_path / "p" / "policy.json").read_text())
    meta["levels"]["ua"] = {**meta["levels"]["ua"], "actors": "rule", "rule": "greedy"}
    (tmp_path / "p" / "policy.json").write_text(json.dumps(meta))
    with pytest.raises(PolicyFolderError, match=r"`levels.ua.rule` is 'greedy', expected 'scripted'"):
        load_policy_folder(tmp_path / "p", levels, "static")
    with pytest.raises(BadMethodValue, match="not a policy folder"):
        make_method(f"hmappo={tmp_path / 'nowhere'}", load_scenario("static"))


def test_hmappo_runs_the_same_episode_twice_and_a_shortened_suite_loads_its_policy(tmp_path):
    export_random(tmp_path / "p", "static", seed=5)
    sc = user_scenario(tmp_path, time={"step_limit_min": 4})
    a = make_method(f"hmappo_sample={tmp_path / 'p'}", sc).run(3).metrics
    b = make_method(f"hmappo_sample={tmp_path / 'p'}", sc).run(3).metrics
    assert a == b and a["steps"] == 24 and a["method"] == "hmappo_sample"
    assert make_method(f"hmappo={tmp_path / 'p'}", sc).run(3).metrics["method"] == "hmappo"
