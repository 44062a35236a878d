"""Learning, seeded: smoke.yaml trains end to end (under 2 minutes here) and the trained hierarchy's
validation J on scale-small is compared with its own random masked policy on the same validation
seeds (the same code path, every level uniform over its masks).

Not met yet (docs/training.md, 'Does it learn'): in the smoke budget the trained policy's J is worse
than random masked, so the assertion is marked xfail(strict=True): it runs and asserts for real, and
the day it passes the strict marker fails the suite, so the marker must then come off."""

import time

import pytest

torch = pytest.importorskip("torch")

from training.config import load_config  # noqa: E402
from training.train import build_models, levels_for, scenario_for, train, validate  # noqa: E402


@pytest.mark.xfail(strict=True, reason="learning in the smoke budget not reached yet: docs/training.md")
def test_smoke_trains_end_to_end_and_beats_its_random_masked_policy(tmp_path):
    torch.set_num_threads(1)
    cfg = load_config("training/configs/smoke.yaml", torch_threads=1)
    t0 = time.perf_counter()
    result = train(cfg, tmp_path / "run", quiet=True)
    assert time.perf_counter() - t0 < 180  # the smoke budget (2 min on an idle machine)
    assert (tmp_path / "run" / "policy" / "policy.json").is_file()
    levels, sc = levels_for(cfg), scenario_for(cfg)
    random_j = validate(build_models(cfg, levels, sc), cfg, levels, sc, replace_random=("cca", "ba", "ua"))
    trained_j = result["validation"]["val_J_median"]
    assert trained_j < random_j["val_J_median"], (trained_j, random_j)
