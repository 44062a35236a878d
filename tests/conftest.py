"""Every ROS participant a test starts (its own watchers, publishers and tools, and the graphs it
launches) discovers only on this machine: no traffic leaves loopback, on a ROS domain no other test
or process holds (the `domain_id` fixture).

The tiers (tests/README.md): `ros` marks the tests that start DDS participants (those that take a
ROS domain, the `domain_id` fixture: the graph tests of tests/test_graph*.py), also `slow`; `slow` those that take more than a few seconds on an idle 2-core machine
(SLOW below, by test name); `make test-fast` runs neither, `make test` everything."""

import os
from pathlib import Path

import pytest

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"

# file -> tests (names without parameters; every parametrisation of one is slow) over ~4 s each
SLOW = {
}


@pytest.hookimpl(tryfirst=True)  # before `-m` deselects on the markers given here
def pytest_collection_modifyitems(config, items):
    seen = {}
    for item in items:
        path = Path(str(item.fspath))
        name = item.originalname if hasattr(item, "originalname") else item.name
        if "domain_id" in getattr(item, "fixturenames", ()):  # it starts ROS participants
            item.add_marker(pytest.mark.ros)
            item.add_marker(pytest.mark.slow)
        if name in SLOW.get(path.name, ()):
            item.add_marker(pytest.mark.slow)
        seen.setdefault(path.name, set()).add(name)
    # a renamed slow test would drop into the fast tier unnoticed: with whole files collected, every
    # name listed for a collected file must exist
    if not any("::" in str(a) for a in config.args):
        stale = [f"{f}::{n}" for f, names in SLOW.items() if f in seen for n in names if n not in seen[f]]
        if stale:
            raise pytest.UsageError(f"tests/conftest.py SLOW lists tests that do not exist: {', '.join(stale)}")


@pytest.fixture
def domain_id(request):
    """A ROS domain of this test's own: leased (an flock, tests/rosgraph.py::lease_domain_for) for
    the test's whole run, so no concurrent test or pytest process on this machine can pick it."""
    from rosgraph import lease_domain_for
    domain, lease = lease_domain_for(request.node.nodeid)
    try:
        yield domain
    finally:
        lease.close()
