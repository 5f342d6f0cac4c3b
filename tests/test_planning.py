"""HierarchicalSC and its parts: the data's transition graph, the cluster MDP, the three modes."""

import gymnasium as gym
import numpy as np
import pytest

from sb3_sc import SCTD3, HierarchicalSC, OfflineDataset
from sb3_sc.common.cells import nearest
from sb3_sc.evaluation import evaluate_zero_shot
from sb3_sc.planning import TransitionGraph, task_mode, value_iteration
from sb3_sc.planning.agent import GIVE_UP

MAZE = "SC/point_mass_maze-v0"
TINY = {"hidden_dim": 32, "branch_dim": 16, "encoder_hidden_dim": 32}


def two_rooms() -> tuple[np.ndarray, np.ndarray]:
    """Transitions of a walk on two 3x3 rooms side by side (cells 0-8 and 9-17, row-major in each),
    whose only connection is a door between cell 5 (middle right of the left room) and cell 12
    (middle left of the right room). Cells 2 and 9 touch across the wall but the walk never crosses it."""
    moves = []
    for room in (0, 9):
        for r in range(3):
            for c in range(3):
                here = room + 3 * r + c
                for dr, dc in ((0, 1), (1, 0), (0, -1), (-1, 0)):
                    if 0 <= r + dr < 3 and 0 <= c + dc < 3:
                        moves += [(here, room + 3 * (r + dr) + c + dc)] * 3
    moves += [(5, 12), (12, 5)] * 3
    moves += [(4, 4)] * 5  # staying put is no edge
    moves += [(0, 17)]  # seen once: below min_count
    pairs = np.array(moves)
    return pairs[:, 0], pairs[:, 1]


@pytest.fixture(scope="module")
def room_graph() -> TransitionGraph:
    src, dst, _ = TransitionGraph.count_edges(*two_rooms(), n_nodes=18, min_count=2)
    return TransitionGraph(18, src, dst, np.ones(len(src)))


def test_graph_has_only_the_edges_the_data_makes(room_graph):
    adj = room_graph.adjacency()
    assert adj[5, 12] and adj[12, 5]
    assert not adj[2, 9] and not adj[9, 2]  # neighbours across the wall: never connected by the data
    assert not adj[0, 17]  # one transition only
    assert not adj.diagonal().any()
    assert adj[:9, 9:].sum() == 1 and adj[9:, :9].sum() == 1


def test_shortest_path_goes_through_the_door(room_graph):
    routes = room_graph.routes_to(9)  # the right room's top-left cell
    path = routes.path(2)  # from the left room's top-right cell, across the wall from 9
    assert path[0] == 2 and path[-1] == 9
    assert 5 in path and 12 in path
    assert path == [2, 5, 12, 9] and routes.cost[2] == 3  # down, through the door, up
    assert routes.path(2, max_hops=2) == path[:3]


def test_step_costs_route_around_an_expensive_cell(room_graph):
    cheap = room_graph.routes_to(8).path(0)
    costly = np.ones(18)
    costly[4] = 100.0  # the centre of the left room
    around = room_graph.routes_to(8, costly).path(0)
    assert len(around) == len(cheap) == 5 and 4 not in around


def test_unreachable_node(room_graph):
    isolated = TransitionGraph(19, room_graph.sources, room_graph.targets, room_graph.steps)
    routes = isolated.routes_to(18)
    assert not routes.reachable(0) and routes.path(0) == [0]


def test_graph_rejects_bad_edges():
    with pytest.raises(ValueError, match="self-loops"):
        TransitionGraph(3, [0, 1], [0, 2], [1.0, 1.0])
    with pytest.raises(ValueError, match="node ids"):
        TransitionGraph(3, [0], [3], [1.0])
    with pytest.raises(ValueError, match="> 0"):
        TransitionGraph(3, [0], [1], [0.0])
    with pytest.raises(ValueError, match="repeated"):
        TransitionGraph(3, [0, 0], [1, 1], [1.0, 2.0])
    with pytest.raises(ValueError, match="length"):
        TransitionGraph(3, [0, 1], [1], [1.0])


def test_value_iteration_on_a_chain_equals_the_exact_answer():
    """Chain 0 <-> 1 <-> 2, edges of 2 and 3 steps, reward only in cluster 2."""
    gamma = 0.9
    graph = TransitionGraph(3, [0, 1, 1, 2], [1, 0, 2, 1], [2.0, 2.0, 3.0, 3.0])
    w = np.array([0.0, 0.0, 1.0])
    plan = value_iteration(graph, w, gamma, tol=1e-12)
    v2 = 1.0 / (1.0 - gamma)
    v1 = gamma**3 * v2
    v0 = gamma**2 * v1
    np.testing.assert_allclose(plan.values, [v0, v1, v2], rtol=1e-9)
    assert plan.next_cluster.tolist() == [1, 2, 2]
    assert plan.destination.tolist() == [2, 2, 2]
    assert plan.route(0) == [0, 1, 2]


def test_value_iteration_weighs_value_against_distance():
    """Cluster 0 sits between a near small reward (1) and a far large one (4, two clusters away)."""
    gamma = 0.5
    graph = TransitionGraph(4, [0, 1, 0, 2, 2, 3], [1, 0, 2, 0, 3, 2], [1.0] * 6)
    near = value_iteration(graph, np.array([0.0, 1.0, 0.0, 1.5]), gamma)  # far goal worth too little
    assert near.destination[0] == 1
    far = value_iteration(graph, np.array([0.0, 1.0, 0.0, 8.0]), gamma)
    assert far.destination[0] == 3 and far.route(0) == [0, 2, 3]
    # staying pays when a cluster's own reward beats every move, e.g. a penalised neighbourhood
    stay = value_iteration(graph, np.array([0.5, -1.0, -1.0, 0.6]), 0.5)
    assert stay.destination[0] == 0


def test_value_iteration_rejects_bad_input():
    graph = TransitionGraph(2, [0], [1], [1.0])
    with pytest.raises(ValueError, match="2 nodes"):
        value_iteration(graph, np.zeros(3), 0.9)
    with pytest.raises(ValueError, match="gamma"):
        value_iteration(graph, np.zeros(2), 1.0)


@pytest.fixture(scope="module")
def model(maze_dataset):
    sc = SCTD3("MlpPolicy", gym.make(MAZE), dataset=maze_dataset, n_clusters=6, latent_dim=4, batch_size=32,
               seed=0, policy_kwargs=TINY)
    sc.learn(60)
    return sc


def test_switch_happens_exactly_when_the_best_cluster_is_entered(model, maze_dataset):
    agent = HierarchicalSC(model, mode="switch", n_cells=50)
    obs = maze_dataset.observations[::50]
    clusters = model.cluster(obs)
    best = int(np.bincount(clusters).argmax())
    w = -np.ones(model.task_dim, np.float32)
    w[best] = model.task_dim - 1.0
    agent.set_task(w)
    outside, inside = obs[clusters != best][:3], obs[clusters == best][:1]
    sc_actions, _ = model.predict(outside, task=w, deterministic=True)
    actions, state = agent.predict(outside, episode_start=np.ones(3, bool))
    np.testing.assert_allclose(actions, sc_actions, atol=1e-6)
    assert not state.switched.any()
    _, state = agent.predict(np.concatenate([outside[:2], inside]))
    assert state.switched.tolist() == [False, False, True]
    target = agent.cluster_states[best]
    assert np.array_equal(agent.plan.target, target)
    # once switched it stays switched, whatever cluster it is in, until its episode starts again
    actions, state = agent.predict(outside)
    assert state.switched.tolist() == [False, False, True]
    driven = agent._act(outside[2:], [target])
    np.testing.assert_allclose(actions[2:], driven, atol=1e-6)
    _, state = agent.predict(outside, episode_start=np.array([False, False, True]))
    assert not state.switched.any()
    # the state passed in is the one used: an env given back its switched state acts switched
    replayed, _ = agent.predict(outside, state=state._replace(switched=np.array([False, False, True])))
    np.testing.assert_allclose(replayed[2:], driven, atol=1e-6)


def test_plan_replans_after_a_detour(model, maze_dataset):
    agent = HierarchicalSC(model, mode="plan", n_cells=80, lookahead=2)
    agent.set_reward(maze_dataset.next_observations, maze_dataset.relabel("goal_15"))
    a, b = maze_dataset.observations[0], maze_dataset.observations[-1]  # far apart: two episodes
    agent.predict(a)
    first = agent.plan
    agent.predict(b)  # pushed elsewhere: the route starts again from where the agent is
    second = agent.plan
    cell_of = nearest(agent._latent(np.stack([a, b])), agent._cell_latent)
    assert first.cells[0] == cell_of[0] and second.cells[0] == cell_of[1]
    for plan in (first, second):
        if len(plan.cells) > 1:  # every hop an edge of the data's graph
            adj = agent.cell_graph.adjacency()
            assert all(adj[i, j] for i, j in zip(plan.cells, plan.cells[1:]))
        assert plan.goal is not None and plan.clusters[-1] == agent._plan.destination[plan.clusters[0]]


def test_plan_commits_to_a_waypoint_aims_closer_when_stalled_and_past_a_hop_it_cannot_make(model, maze_dataset):
    agent = HierarchicalSC(model, n_cells=80, lookahead=3, patience=2, min_count=1)
    agent.set_goal(maze_dataset.next_observations[900])  # the first episode passes there: a route exists
    start = maze_dataset.observations[0]
    _, state = agent.predict(start)
    route = agent.plan.cells
    assert len(route) > 4, "the test needs a route of 4+ hops"
    assert state.waypoint[0] == route[3] and np.array_equal(agent.plan.goal, agent.cell_states[route[3]])
    _, state = agent.predict(start)  # no progress: the waypoint is kept
    assert state.stalled[0] == 1 and state.waypoint[0] == route[3]
    _, state = agent.predict(start)  # no progress for `patience` steps: commit to the next cell instead
    assert state.stalled[0] == 0 and state.waypoint[0] == route[1]
    assert np.array_equal(agent.plan.goal, agent.cell_states[route[1]])
    agent.predict(start)
    _, state = agent.predict(start)  # stuck on that very hop too: aim past it, `lookahead` hops ahead
    assert state.stalled[0] == 0 and state.waypoint[0] == route[3]
    _, state = agent.predict(start, episode_start=np.array([True]))
    assert state.waypoint[0] == route[3] and state.stalled[0] == 0


def test_auto_mode_hands_a_route_without_progress_to_the_sc_policy(model, maze_dataset):
    start = maze_dataset.observations[0]
    agent = HierarchicalSC(model, n_cells=80, patience=1, min_count=1)
    here = model.cluster(start[None])[0]
    at_home = maze_dataset.next_observations[model.cluster(maze_dataset.next_observations) == here][-1]
    agent.set_goal(at_home)  # in its destination's cluster, staying is no stall
    for _ in range(2 * GIVE_UP):
        _, state = agent.predict(start)
    assert not state.handed_over[0] and state.unimproved[0] == 0
    away = np.flatnonzero(model.cluster(maze_dataset.next_observations) != here)
    goal = maze_dataset.next_observations[away[len(away) // 2]]
    agent.set_goal(goal)
    assert agent.acting_mode == "plan"
    # the tiny model's clusters are its episodes, which no edge joins: head from the start for the goal's
    # cluster, which no route reaches, so the cost to go never falls
    agent._plan.destination[here] = model.cluster(goal[None])[0]
    for _ in range(GIVE_UP):  # the first step sets the destination, then GIVE_UP - 1 steps without progress
        _, state = agent.predict(start)
        assert not state.handed_over[0] and agent.plan.goal is not None
    action, state = agent.predict(start)  # the GIVE_UP-th: handed over, and the SC policy acts at once
    assert state.handed_over[0] and state.unimproved[0] == GIVE_UP and agent.plan.goal is None
    np.testing.assert_allclose(action, model.predict(start, deterministic=True, task=agent.task)[0], atol=1e-6)
    _, state = agent.predict(start, episode_start=np.array([True]))
    assert not state.handed_over[0] and agent.plan.goal is not None  # a new episode plans again

    def hands_over(agent: HierarchicalSC) -> bool:
        agent._plan.destination[here] = model.cluster(goal[None])[0]
        for step in range(2 * GIVE_UP):
            _, state = agent.predict(start, episode_start=np.array([step == 0]))
        return bool(state.handed_over[0])

    agent.mode = "plan"  # asked to plan, after the task was set: it plans
    assert not hands_over(agent)
    agent.mode = "auto"
    assert hands_over(agent)
    agent.set_task(agent.task, kind="place")  # the explorer's place: planned whatever task_mode says
    assert not hands_over(agent)


def test_targets_are_the_mean_of_the_best_samples(model, maze_dataset):
    agent = HierarchicalSC(model, n_cells=50)
    r = maze_dataset.relabel("goal_05")
    agent.set_reward(maze_dataset.next_observations, r)
    clusters = model.cluster(maze_dataset.next_observations)
    margin = 0.01 * (r.max() - r.min())
    for c in np.unique(clusters):
        mine = clusters == c
        best = mine & (r >= r[mine].max() - margin)
        np.testing.assert_allclose(agent._targets[c], maze_dataset.next_observations[best].mean(0), atol=1e-6)
    absent = np.setdiff1d(np.arange(model.task_dim), clusters)
    np.testing.assert_array_equal(agent._targets[absent], agent.cluster_states[absent])


def test_bad_use_gets_a_clear_error(model, maze_dataset):
    with pytest.raises(ValueError, match="no task"):
        HierarchicalSC(model, n_cells=20).predict(maze_dataset.observations[0])
    agent = HierarchicalSC(model, n_cells=20)
    with pytest.raises(ValueError, match="rewards"):
        agent.set_reward(maze_dataset.next_observations[:10], np.zeros(9))
    with pytest.raises(ValueError, match="shape"):
        agent.set_task(np.zeros(3))
    with pytest.raises(ValueError, match="mode"):
        HierarchicalSC(model, mode="teleport")
    laplacian = SCTD3("MlpPolicy", gym.make(MAZE), dataset=maze_dataset, features="laplacian", n_clusters=6,
                      latent_dim=4, policy_kwargs=TINY)
    with pytest.raises(ValueError, match="goal reacher"):
        HierarchicalSC(laplacian)
    assert HierarchicalSC.supports(model) and not HierarchicalSC.supports(laplacian)
    unclustered = SCTD3("MlpPolicy", gym.make(MAZE), dataset=maze_dataset, clustering=None, latent_dim=4,
                        policy_kwargs=TINY)
    with pytest.raises(ValueError, match="clustered"):
        HierarchicalSC(unclustered)


def test_auto_mode_plans_for_places_and_acts_plainly_for_ways_of_moving(model):
    agent = HierarchicalSC(model, n_cells=20)
    assert agent.mode == "auto"
    goal = np.zeros(model.task_dim)
    goal[3] = 1.0
    agent.set_task(goal)  # one cluster: a place to reach
    assert agent.acting_mode == "plan" and task_mode(goal) == "plan"
    moving = np.linspace(0.0, 1.0, 20)  # valued along a motion: 10 of 20 clusters in the top half
    assert task_mode(moving) == "sc" and task_mode(np.ones(20)) == "sc"
    assert task_mode(np.r_[np.zeros(18), 1.0, 0.9]) == "plan"  # 2 of 20 = the place share, 10%
    assert HierarchicalSC(model, n_cells=20, mode="switch").acting_mode == "switch"


def test_a_place_heads_for_the_best_cluster_however_far_where_w_itself_stays(model, maze_dataset):
    agent = HierarchicalSC(model, mode="plan", n_cells=40)
    obs = maze_dataset.observations[:1]
    here = int(model.cluster(obs)[0])
    line = [here, *(c for c in range(model.task_dim) if c != here)]  # clusters in a row, 100 steps apart
    src, dst = np.array(line[:-1] + line[1:]), np.array(line[1:] + line[:-1])
    agent.cluster_graph = TransitionGraph(model.task_dim, src, dst, np.full(len(src), 100.0))
    far = line[-1]
    w = np.zeros(model.task_dim, np.float32)
    w[far], w[here] = 1.0, 0.9  # the best place is 500 steps away; nearly as good is here
    agent.set_task(w)
    agent.predict(obs, episode_start=np.ones(1, bool))
    assert agent.plan.clusters[-1] == here  # discounted (0.99^500), the far cluster is not worth the way
    agent.set_task(w, kind="place")
    agent.predict(obs, episode_start=np.ones(1, bool))
    assert agent.acting_mode == "plan" and agent.plan.clusters == line
    np.testing.assert_array_equal(agent.task, w)  # the task itself is unchanged


@pytest.mark.parametrize("mode", ["plan", "switch", "sc"])
def test_every_mode_end_to_end_and_save_load(model, mode, tmp_path):
    agent = HierarchicalSC(model, mode=mode, n_cells=60)
    results = evaluate_zero_shot(agent, MAZE, ["goal_00"], n_episodes=1, n_reward_samples=500, keep_observations=True)
    assert results["goal_00"]["success"] is not None and len(results["goal_00"]["observations"][0]) == 1001
    path = agent.save(tmp_path / "agent.zip")
    loaded = HierarchicalSC.load(path, model)
    assert loaded.mode == mode and loaded.cell_graph.n_nodes == agent.cell_graph.n_nodes
    np.testing.assert_array_equal(loaded.cell_graph.steps, agent.cell_graph.steps)
    w = agent.set_reward(model.dataset.next_observations[:500], model.dataset.relabel("goal_00")[:500])
    loaded.set_reward(model.dataset.next_observations[:500], model.dataset.relabel("goal_00")[:500])
    obs = model.dataset.observations[:4]
    np.testing.assert_allclose(loaded.predict(obs)[0], agent.predict(obs)[0], atol=1e-6)
    assert np.array_equal(loaded.task, w)
    with pytest.raises(ValueError, match="not a saved HierarchicalSC"):
        HierarchicalSC.load(tmp_path / "missing.zip", model)


def test_repeated_states_leave_no_cell_without_a_state(model, maze_dataset):
    """Identical observations in several rows can seed several cells, and only one of them gets the
    members: the others keep their seed state, so every waypoint is a real state."""
    d = maze_dataset
    twice = OfflineDataset(*(np.concatenate([a, a]) for a in (d.observation_rows, d.action_rows, d.discount_rows,
                                                                 d.physics_rows, d.episode_lengths)), domain=d.domain)
    agent = HierarchicalSC(model, dataset=twice, n_cells=len(twice.observation_rows))  # every row seeds a cell
    assert np.isfinite(agent.cell_states).all()
    rows = {tuple(r) for r in d.observation_rows}
    assert all(tuple(state) in rows for state in agent.cell_states[:: len(d.observation_rows) // 7])
