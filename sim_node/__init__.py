"""FireFightSim: the simulator core (no ROS import).

Numba's on-disk cache is keyed by each function's own source file only, so a kernel that calls
`core.check_command` from another file would keep running the old version after an edit. The cache
therefore lives in a folder named by a hash of every file holding compiled code, set here, before any
of them is imported (they all import sim_node first)."""

import hashlib
import os
from pathlib import Path

import numba

_ROOT = Path(__file__).resolve().parent.parent
# every file with a compiled kernel (tests/test_layers.py checks this list against the sources)
KERNEL_FILES = ("sim_node/core.py", "sim_node/geometry.py", "sim_node/rng.py", "sim_node/view.py", "uav_node/ua.py",
                "base_node/ba.py", "command_center_node/cca.py", "firefight/baselines/reference.py",
                "firefight/baselines/grid_astar.py", "firefight/baselines/ga.py", "firefight/baselines/plan_cost.py",
                "firefight/levels/slots.py", "firefight/runtime/centralised.py")


def _kernel_cache_dir() -> str:
    digest = hashlib.sha256()
    for name in KERNEL_FILES:
        path = _ROOT / name
        digest.update(path.read_bytes() if path.exists() else b"")
    base = os.environ.get("NUMBA_CACHE_DIR") or str(Path.home() / ".cache" / "firefight-numba")
    return str(Path(base) / digest.hexdigest()[:16])


numba.config.CACHE_DIR = _kernel_cache_dir()
