"""Learning, seeded: smoke.yaml's trainer (scale-small, 16 environments, its lr schedule over 40
updates) stopped after 20 updates, then exported; the trained hierarchy's validation J (sampled
with a fixed seed, as `hmappo_sample=DIR` plays) on validation seeds 10000-10007 must beat its own
random masked policy on the same seeds (every level uniform over its masks), and replacing the
trained UAs by random masked play must make it worse.

The run is seeded (docs/training.md gives its curve: 13.9 at update 10, 12.6 at 20, against
~100 for random masked). It is the one slow test of the trainer (~1.5 min on
an idle machine, up to ~3 under load): learning cannot be shown in less here. Marked slow
(tests/conftest.py); its wall time is measured by `bench/bench_time_bounds.py --only learning`."""

import pytest

torch = pytest.importorskip("torch")

from firefight.training.config import load_config  # noqa: E402
from firefight.training.models import build_models, levels_for, scenario_for  # noqa: E402
from firefight.training.rollout import validate  # noqa: E402
from firefight.training.train import train  # noqa: E402


def test_smoke_trains_and_the_sampled_hierarchy_beats_its_random_masked_policy(tmp_path):
    torch.set_num_threads(1)
    cfg = load_config("training/configs/smoke.yaml", torch_threads=1)
    assert cfg.validation.seeds == (10000, 10007) and not cfg.validation.greedy and cfg.seed == 0
    result = train(cfg, tmp_path / "run", quiet=True, stop_after=20)
    assert (tmp_path / "run" / "policy" / "policy.json").is_file()
    assert result["last"]["update"] == 20
    trained = result["validation"]["val_J_median"]
    levels, sc = levels_for(cfg), scenario_for(cfg)
    untrained = build_models(cfg, levels, sc)
    random_all = validate(untrained, cfg, levels, sc, replace_random=("cca", "ba", "ua"))["val_J_median"]
    assert trained < 0.5 * random_all, (trained, random_all)
    # the learnt level: the trained hierarchy with its UAs replaced by random masked play is worse
    models = build_models(cfg, levels, sc)
    ck = torch.load(tmp_path / "run" / "checkpoint.pt", weights_only=False)
    for lv, m in models.items():
        m.load_state_dict(ck["models"][lv])
    without_ua = validate(models, cfg, levels, sc, replace_random=("ua",))["val_J_median"]
    assert without_ua > trained, (without_ua, trained)
