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

# file -> tests (names without parameters: every parametrisation of one is slow): those over 10 s in
# a --durations run on the loaded 2-core machine (~2 s idle), which left the fast tier under 2 min
SLOW = {
    "test_agents.py": {"test_episodes_equal_the_regression_reference"},
    "test_baselines_batch.py": {"test_batch_of_four_seeds_equals_four_single_runs"},
    "test_calibration.py": {"test_calibrate_runs_end_to_end"},
    "test_eval.py": {"test_plot_draws_the_figures_from_eval_folders"},
    "test_flat_env.py": {"test_rewards_match_the_paper_reward_derived_from_the_simulator"},
    "test_ga.py": {"test_model_within_15_percent_of_the_simulator_with_spread_on",
                   "test_ga_beats_random_search_at_equal_evaluations",
                   "test_ga_episode_is_deterministic_and_named_by_its_config", "test_ga_plans_respect_the_constraints"},
    "test_grid_astar.py": {"test_routes_between_sites_match_dijkstra_on_a_suite_layout"},
    "test_hierarchy.py": {"test_same_seed_same_episode_and_random_drops_water", "test_sim_cli_runs_the_hierarchy_methods"},
    "test_inbox.py": {"test_any_interleaving_of_the_streams_gives_the_bus_episode"},
    "test_injections.py": {"test_firefight_sim_and_eval_inject"},
    "test_levels.py": {"test_masks_equal_simulator_feasibility_both_ways", "test_view_from_messages_matches_the_simulator",
                       "test_masked_actions_are_never_refused"},
    "test_optimizer.py": {"test_optimizer_episode_flies_planned_and_refuses_nothing", "test_routing_batch_equals_single_runs",
                          "test_routing_plan_is_feasible", "test_the_branch_limit_stops_a_search_and_keeps_its_best_plan",
                          "test_a_uav_short_of_fuel_for_every_drop_is_routed_from_its_base_refuelled"},
    "test_policy_folder.py": {"test_a_random_folder_has_its_metadata_and_loads_shared_or_per_agent",
                              "test_hmappo_runs_the_same_episode_twice_and_a_shortened_suite_loads_its_policy"},
    "test_rules.py": {"test_way_home_stays_affordable_under_the_reference_policy",
                      "test_fuel_never_negative_and_reserve_on_every_landing_under_random_commands"},
    "test_scenarios.py": {"test_layouts_do_not_depend_on_the_blas_kernel"},
    "test_train.py": {"test_export_equals_eager_over_1000_steps_and_runs_as_hmappo",
                      "test_a_rollout_is_cut_into_sequences_aligned_with_episode_resets",
                      "test_kickstarting_brings_the_learner_to_the_teachers_actions",
                      "test_checkpoint_then_resume_gives_the_same_next_update"},
    "test_train_learning.py": {"test_smoke_trains_and_the_sampled_hierarchy_beats_its_random_masked_policy"},
    "test_train_variants.py": {"test_flat_mappo_trains_exports_and_runs_as_flat_mappo_dir",
                               "test_a_variant_trains_and_exports_on_the_same_code_path",
                               "test_rule_levels_play_the_scripted_rule_are_never_trained_and_export_as_the_rule"},
    "test_train_workers.py": {"test_two_workers_share_the_environments_hold_the_same_weights_and_resume_exactly"},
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
