"""Training in two worker processes (training/train.py `workers: 2`): the workers play the same
environments as one process would, hold the same weights after every update (the gradients are
averaged over gloo on loopback), and a checkpointed run resumes exactly."""

import pickle

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from test_train import tiny_config  # noqa: E402
from firefight.training.models import build_models, levels_for, scenario_for  # noqa: E402
from firefight.training.train import train  # noqa: E402


def workers_state(run_dir):
    ck = torch.load(run_dir / "checkpoint.pt", weights_only=False)
    return ck, [pickle.loads(w["collector"]) for w in ck["workers"]]


def test_two_workers_share_the_environments_hold_the_same_weights_and_resume_exactly(tmp_path):
    one = tiny_config(tmp_path, num_envs=4, total_updates=2, checkpoint_every=1)
    two = tiny_config(tmp_path, num_envs=4, total_updates=2, checkpoint_every=1, workers=2)
    train(one, tmp_path / "one", quiet=True, export=False)
    train(two, tmp_path / "straight", quiet=True, export=False)  # raises if the workers' weights differ
    train(two, tmp_path / "resumed", quiet=True, export=False, stop_after=1)
    train(two, tmp_path / "resumed", resume=True, quiet=True, export=False)

    ck_one, (solo,) = workers_state(tmp_path / "one")
    ck_a, collectors = workers_state(tmp_path / "straight")
    ck_b, _ = workers_state(tmp_path / "resumed")
    # the same environments as one process: the run's seed root split between the workers
    assert [c.num_envs for c in collectors] == [2, 2]
    assert np.array_equal(np.concatenate([c.venv.seeds for c in collectors]), solo.venv.seeds)
    assert len({w["weights"] for w in ck_a["workers"]}) == 1
    # interrupted after update 1 and resumed: bit-identical to the straight run
    assert ck_a["update"] == ck_b["update"] == 2
    for level in ("cca", "ba", "ua"):
        for part in ("actors", "critics", "behaviour"):
            for k, v in ck_a["models"][level][part].items():
                assert torch.equal(v, ck_b["models"][level][part][k]), (level, part, k)
    # training moved the weights (the averaged gradients were applied), differently from one process
    head = "0.head.weight"
    torch.manual_seed(two.seed)
    initial = build_models(two, levels_for(two), scenario_for(two))["ua"].actors.state_dict()[head]
    assert not torch.equal(ck_a["models"]["ua"]["actors"][head], initial)
    assert not torch.equal(ck_a["models"]["ua"]["actors"][head], ck_one["models"]["ua"]["actors"][head])
    rows = (tmp_path / "straight" / "metrics.csv").read_text().splitlines()
    header = rows[0].split(",")
    assert len(rows) == 3 and rows[1].split(",")[header.index("workers")] == "2"
    env_steps = int(rows[2].split(",")[header.index("env_steps")])
    assert env_steps == 2 * two.rollout_steps * two.num_envs  # both workers' steps counted


def test_a_bad_workers_count_names_the_field(tmp_path):
    from firefight.training.config import TrainConfigError
    with pytest.raises(TrainConfigError, match="workers"):
        tiny_config(num_envs=3, workers=2)


def test_a_checkpoint_from_before_workers_resumes_exactly(tmp_path):
    cfg = tiny_config(tmp_path, total_updates=2, checkpoint_every=1)
    train(cfg, tmp_path / "straight", quiet=True, export=False)
    train(cfg, tmp_path / "old", quiet=True, export=False, stop_after=1)
    path = tmp_path / "old" / "checkpoint.pt"
    ck = torch.load(path, weights_only=False)
    state = ck.pop("workers")[0]
    ck.update({k: state[k] for k in ("collector", "generator", "torch_rng")})  # one process's state at the top
    torch.save(ck, path)
    train(cfg, tmp_path / "old", resume=True, quiet=True, export=False)
    a = torch.load(tmp_path / "straight" / "checkpoint.pt", weights_only=False)["models"]["ua"]["actors"]
    b = torch.load(path, weights_only=False)["models"]["ua"]["actors"]
    assert all(torch.equal(a[k], b[k]) for k in a)
