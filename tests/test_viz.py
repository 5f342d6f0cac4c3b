"""The figures of Section 5.3 (sb3_sc.viz), model.explain, `sb3-sc viz` and the page in headless Chromium."""

import contextlib
import itertools
import json
import os
import shutil
import subprocess
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch

pytest.importorskip("matplotlib")
pytest.importorskip("sklearn")
iio = pytest.importorskip("imageio.v3")
from PIL import Image  # noqa: E402  (matplotlib's dependency)

import sc_envs  # noqa: E402
from sb3_sc import SCTD3, HierarchicalSC  # noqa: E402
from sb3_sc.common.datasets import reward_samples  # noqa: E402
from sb3_sc.viz.clusters import plot_cluster_partition  # noqa: E402
from sb3_sc.viz.control import discounted_visits, plot_occupancy_matching, plot_route_control  # noqa: E402
from sb3_sc.viz.figures import DPI, PANEL_INCHES  # noqa: E402
from sb3_sc.viz.latents import plot_latent_embeddings  # noqa: E402
from sb3_sc.viz.occupancy import plot_occupancy, plot_reward_approximation  # noqa: E402
from sb3_sc.viz.overview import write_report  # noqa: E402
from sb3_sc.viz.plane import Plane  # noqa: E402
from sb3_sc.viz.values import plot_value_map  # noqa: E402
from sb3_sc.viz.waypoints import plot_planner  # noqa: E402

MAZE = "SC/point_mass_maze-v0"
TINY = {"hidden_dim": 32, "branch_dim": 16, "encoder_hidden_dim": 32}
STEPS = 12  # zero-shot episodes are cut after this many steps
TASK = "goal_07"


def train(data, **kwargs) -> SCTD3:
    model = SCTD3("MlpPolicy", MAZE, dataset=data, n_clusters=8, latent_dim=4, batch_size=32, seed=0,
                  policy_kwargs=TINY, **kwargs)
    return model.learn(50)


@pytest.fixture(scope="module")
def model(maze_dataset) -> SCTD3:
    return train(maze_dataset)


@pytest.fixture(scope="module")
def plane(model) -> Plane:
    return Plane.of(model, resolution=14)


@pytest.fixture(scope="module")
def reward_figure(model, plane, tmp_path_factory):
    return plot_reward_approximation(model, TASK, tmp_path_factory.mktemp("reward") / "reward.png", plane=plane,
                                     episode_steps=STEPS)


def check_image(path: Path, panels: int) -> np.ndarray:
    """The PNG is ``panels`` fixed-size panels wide, and not blank; returns its pixels."""
    with Image.open(path) as image:
        assert image.size == (round(PANEL_INCHES[0] * DPI * panels), round(PANEL_INCHES[1] * DPI))
        pixels = np.asarray(image.convert("RGB"))
    assert pixels.std() > 10 and len(np.unique(pixels.reshape(-1, 3), axis=0)) > 20
    return pixels


def first_step(model, task_vector) -> np.ndarray:
    """The observation after one step of pi(s0; w) from the standard reset (seed 0)."""
    env = gym.make(MAZE)
    obs = env.reset(seed=0)[0]
    return env.step(model.predict(obs, task=task_vector, deterministic=True)[0])[0]


def test_plane_is_the_mazes_free_space(plane):
    assert plane.maze and len(plane.states) == plane.free.sum()
    assert plane.geometry.is_free(plane.xy).all()
    np.testing.assert_array_equal(plane.states[:, :2], plane.xy)
    assert not plane.states[:, 2:].any()  # at rest
    x0, x1, y0, y1 = plane.extent
    gx, gy = plane.default_goal()[:2]
    assert gx > 0.5 * (x0 + x1) and gy < 0.5 * (y0 + y1)  # the bottom-right room


def test_latent_plane(model, reward_figure, tmp_path):
    """The robots' plane (here on the maze's data): the latent of dataset states, embedded in 2-D."""
    from sklearn.decomposition import PCA

    plane = Plane.of(model, n_points=120, embedding="pca", latent=True)
    assert not plane.maze and plane.free is None and len(plane.states) == 120
    expected = PCA(n_components=2, random_state=0).fit_transform(model.latent(plane.states).astype(np.float64))
    np.testing.assert_allclose(np.abs(plane.xy), np.abs(expected), atol=1e-4)
    np.testing.assert_array_equal(plane.locate(plane.states[:7], model), plane.xy[:7])  # a state is placed on itself
    figure = plot_occupancy(model, reward_figure.trajectory, reward_figure.task_vector, tmp_path / "occ.png",
                            plane=plane, frames=3, stills=2)
    check_image(figure.path, 2)


def test_value_map(model, plane, tmp_path):
    figure = plot_value_map(model, tmp_path / "values.png", plane=plane)
    reacher = model.policy.goal_reacher
    goals = np.repeat(figure.goal[None], len(figure.states), 0)
    steps = reacher.one_way_steps(model.as_states(figure.states), model.as_states(goals)).numpy()
    np.testing.assert_allclose(reacher.steps_from_q(torch.as_tensor(figure.q)).numpy(), steps, rtol=1e-4, atol=1e-3)
    np.testing.assert_allclose(figure.latent_distance,
                               np.linalg.norm(model.latent(figure.states) - model.latent(goals), axis=-1),
                               rtol=1e-5, atol=1e-6)
    check_image(figure.path, 2)


def test_cluster_partition_diameters(model, plane, tmp_path):
    figure = plot_cluster_partition(model, tmp_path / "clusters.png", plane=plane)
    np.testing.assert_array_equal(figure.clusters, model.cluster(plane.states))
    for c in range(model.task_dim):
        members = figure.states[figure.clusters == c]
        if len(members) == 0:
            assert np.isnan(figure.diameters[c]) and np.isnan(figure.geodesic_diameters[c])
            continue
        if len(members) == 1:
            assert figure.diameters[c] == figure.geodesic_diameters[c] == 0.0
            continue
        a, b = np.array(list(itertools.combinations(range(len(members)), 2))).T  # every pair inside the cluster
        assert figure.diameters[c] == pytest.approx(model.distance(members[a], members[b]).max(), rel=1e-4)
        geodesic = plane.geometry.geodesic(members[a, :2], members[b, :2], 60)
        assert figure.geodesic_diameters[c] == pytest.approx(geodesic.max())
    check_image(figure.path, 2)


def test_latent_embeddings_of_several_models(model, maze_dataset, tmp_path):
    from sklearn.decomposition import PCA

    laplacian = train(maze_dataset, features="laplacian")
    figure = plot_latent_embeddings([model, laplacian], tmp_path / "latents.png", n_points=150, method="pca")
    assert list(figure.embeddings) == ["raw states", "SC + Minpath", "SC + Laplacian"]
    for (name, xy), points in zip(figure.embeddings.items(),
                                  (figure.states, model.latent(figure.states), laplacian.latent(figure.states))):
        expected = PCA(n_components=2, random_state=0).fit_transform(points.astype(np.float64))
        np.testing.assert_allclose(np.abs(xy), np.abs(expected), atol=1e-4, err_msg=name)  # up to each axis' sign
    assert np.corrcoef(figure.colours[:, 0], figure.states[:, 0])[0, 1] > 0.99  # red follows x
    assert np.corrcoef(figure.colours[:, 1], figure.states[:, 1])[0, 1] > 0.99  # green follows y
    check_image(figure.path, 3)


def test_reward_approximation_is_phi_w(model, maze_dataset, reward_figure):
    figure = reward_figure
    samples = reward_samples(maze_dataset, TASK)
    cluster = model.cluster(samples[0])
    for c in np.unique(cluster):  # Eq. (10): w_c is the mean reward of the samples in cluster c
        assert figure.w[c] == pytest.approx(samples[1][cluster == c].mean(), rel=1e-4, abs=1e-6)
    np.testing.assert_allclose(figure.approximation, model.features(figure.states) @ figure.w, rtol=1e-5)
    physics = np.zeros((len(figure.states), 4))
    physics[:, :2] = figure.states[:, :2]
    np.testing.assert_array_equal(figure.reward, sc_envs.reward_fn("point_mass_maze", TASK)(physics))
    np.testing.assert_allclose(figure.task_vector, model.infer_task(*samples))
    assert figure.trajectory.shape == (STEPS + 1, 4)
    np.testing.assert_allclose(figure.trajectory[1], first_step(model, figure.task_vector), atol=1e-6)
    check_image(figure.path, 2)


def test_occupancy_gif_one_frame_per_step(model, plane, reward_figure, tmp_path):
    figure = plot_occupancy(model, reward_figure.trajectory, reward_figure.task_vector, tmp_path / "occ.png",
                            plane=plane, frames=8, stills=3)
    assert len(figure.steps) == 8 and figure.steps[0] == 0 and figure.steps[-1] == STEPS
    for t, psi in zip(figure.steps, figure.occupancy):
        np.testing.assert_allclose(psi, model.successor_clusters(figure.trajectory[t][None],
                                                                 task=figure.task_vector)[0], rtol=1e-5)
    frames = iio.imread(figure.gif, index=None)
    assert frames.shape[0] == len(figure.steps)
    assert frames.shape[1:3] == (figure.frame_size[1], figure.frame_size[0])
    assert len({frame.tobytes() for frame in frames}) == len(frames)
    assert len(figure.stills) == 3 and set(figure.stills) <= set(figure.steps)
    check_image(figure.path, 3)


def test_route_control_edits_w(model, plane, tmp_path):
    figure = plot_route_control(model, tmp_path / "control.png", plane=plane, episode_steps=STEPS)
    first, second = figure.tasks
    assert int(np.argmax(first)) == figure.target and len(figure.penalised[0]) == 0
    route = model.cluster(figure.trajectories[0])
    np.testing.assert_array_equal(figure.penalised[1], np.setdiff1d(route, [figure.target, route[0]]))
    others = np.setdiff1d(np.arange(model.task_dim), [*figure.penalised[1], figure.target])
    if len(figure.penalised[1]) and len(others):
        assert second[figure.penalised[1]].max() < second[others].min() < second[figure.target]
    for w, trajectory, reached in zip(figure.tasks, figure.trajectories, figure.reached):
        assert np.linalg.norm(w) == pytest.approx(np.sqrt(model.task_dim), rel=1e-5)
        np.testing.assert_allclose(trajectory[1], first_step(model, w), atol=1e-6)
        assert reached == (figure.target in model.cluster(trajectory))
    check_image(figure.path, 2)


def test_discounted_visits_by_hand(model, plane):
    clusters = model.cluster(plane.states)
    a, b = plane.states[clusters == clusters[0]][0], plane.states[clusters != clusters[0]][0]
    g = model.gamma
    visits = discounted_visits(model, np.stack([a, a, b]))
    expected = np.zeros(model.task_dim)
    expected[clusters[0]] = 1 + g
    expected[model.cluster(b[None])[0]] = g**2 + g**3 / (1 - g)  # and stays in b's cluster after the path
    np.testing.assert_allclose(visits, expected)
    assert visits.sum() == pytest.approx(1 / (1 - g))


def test_occupancy_matching(model, plane, tmp_path):
    figure = plot_occupancy_matching(model, tmp_path / "matching.png", plane=plane, episode_steps=STEPS, horizon=30)
    assert figure.desired.sum() == pytest.approx(1 / (1 - model.gamma))
    np.testing.assert_allclose(figure.desired, discounted_visits(model, figure.desired_path), rtol=1e-5)
    np.testing.assert_allclose(figure.task_vector, model.task_from_occupancy(figure.start, figure.desired), atol=1e-5)
    np.testing.assert_allclose(figure.predicted, model.successor_clusters(figure.start[None],
                                                                          task=figure.task_vector)[0], rtol=1e-5)
    np.testing.assert_allclose(figure.trajectory[0], figure.start)
    np.testing.assert_allclose(figure.achieved, discounted_visits(model, figure.trajectory))
    check_image(figure.path, 3)


def test_planner_waypoints_beside_the_policy(model, maze_dataset, tmp_path):
    agent = HierarchicalSC(model, n_cells=40)
    figure = plot_planner(agent, TASK, tmp_path / "planning.png", episode_steps=STEPS)
    assert list(figure.trajectories) == ["SC policy", "planning agent"]
    assert all(t.shape == (STEPS + 1, 4) for t in figure.trajectories.values())
    assert figure.waypoints.ndim == 2 and figure.waypoints.shape[1] == 4
    samples = reward_samples(maze_dataset, TASK)
    assert figure.goal == pytest.approx(tuple(samples[0][np.argmax(samples[1]), :2]))
    with Image.open(figure.path) as image:
        assert image.size == figure.size


def test_explain(model, maze_dataset):
    w = model.infer_task(*reward_samples(maze_dataset, TASK))
    obs = maze_dataset.observations[5]
    explanation = model.explain(obs, task=w, top=3)
    psi = model.successor_clusters(obs[None], task=w)[0]
    assert [c.cluster for c in explanation.top] == list(np.argsort(-psi, kind="stable")[:3])
    for c in explanation.top:
        assert c.time == pytest.approx(psi[c.cluster]) and c.share == pytest.approx(psi[c.cluster] * (1 - model.gamma))
        if c.centre is not None:
            assert model.cluster(c.centre[None])[0] == c.cluster
    assert explanation.cluster == model.cluster(obs[None])[0]
    text = str(explanation)
    assert len(text.splitlines()) == 2 + 3 and f"{explanation.top[0].time:.1f}" in text
    model.set_task(w)
    assert [c.cluster for c in model.explain(obs).top] == [c.cluster for c in model.explain(obs, task=w).top]
    sf = SCTD3("MlpPolicy", MAZE, dataset=maze_dataset, clustering=None, latent_dim=4, policy_kwargs=TINY)
    with pytest.raises(ValueError, match="clustered"):
        sf.explain(obs, task=np.ones(4, np.float32))


# --- the page in headless Chromium -----------------------------------------------------------------


class DevTools:
    """A minimal Chrome DevTools protocol client on the browser's websocket (flattened page sessions)."""

    def __init__(self, url: str) -> None:
        from websockets.sync.client import connect

        self.socket = connect(url, max_size=None, open_timeout=30)
        self.calls = 0
        self.events: list[dict] = []

    def send(self, method: str, session: str | None = None, **params) -> dict:
        self.calls += 1
        self.socket.send(json.dumps({"id": self.calls, "method": method, "params": params,
                                     **({"sessionId": session} if session else {})}))
        while True:
            message = json.loads(self.socket.recv(timeout=60))
            if message.get("id") == self.calls:
                assert "error" not in message, message["error"]
                return message["result"]
            self.events.append(message)

    def wait_for(self, method: str) -> None:
        while not any(e.get("method") == method for e in self.events):
            self.events.append(json.loads(self.socket.recv(timeout=60)))

    def errors(self) -> list[dict]:
        """Console errors, uncaught exceptions and error log entries seen so far."""
        return [e for e in self.events
                if e.get("method") == "Runtime.exceptionThrown"
                or (e.get("method") == "Runtime.consoleAPICalled" and e["params"]["type"] in ("error", "assert"))
                or (e.get("method") == "Log.entryAdded" and e["params"]["entry"]["level"] == "error")]


@contextlib.contextmanager
def chromium(profile: Path):
    """Headless Chromium with a fresh profile, driven through DevTools; skipped if there is none (failed under CI)."""
    exe = shutil.which("chromium")
    if exe is None:
        if os.environ.get("CI") == "true":
            pytest.fail("chromium is missing: .ci/run installs it (apt-get install -y chromium)")
        pytest.skip("chromium is not installed (apt-get install -y chromium)")
    process = subprocess.Popen([exe, "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                                "--disable-component-update", "--disable-sync", "--no-first-run",
                                f"--user-data-dir={profile}", "--remote-debugging-port=0", "about:blank"],
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        port_file, deadline = profile / "DevToolsActivePort", time.monotonic() + 60
        while not (port_file.exists() and len(port_file.read_text().split()) >= 2):
            assert process.poll() is None and time.monotonic() < deadline, "chromium did not start"
            time.sleep(0.1)
        port, path = port_file.read_text().split()[:2]
        yield DevTools(f"ws://127.0.0.1:{port}{path}")
    finally:
        process.terminate()
        try:
            process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            process.kill()


def test_report_and_page_in_chromium(model, maze_dataset, tmp_path):
    laplacian = train(maze_dataset, features="laplacian")
    report = write_report(model, tmp_path / "viz", compare=[laplacian], task=TASK,
                          agent=HierarchicalSC(model, n_cells=40), episode_steps=STEPS, resolution=14, frames=6,
                          n_points=120, embedding="pca")
    assert list(report.figures) == ["values", "clusters", "latents", "reward", "occupancy", "control", "matching",
                                    "planning"] and not report.skipped
    explorer = report.explorer
    np.testing.assert_allclose(explorer.occupancy, model.successor_clusters(explorer.trajectory,
                                                                            task=explorer.task_vector), rtol=1e-5)
    step = 7
    expected = np.sort(explorer.occupancy[step])[::-1][:5]

    with chromium(tmp_path / "profile") as tools:
        target = tools.send("Target.createTarget", url="about:blank")["targetId"]
        session = tools.send("Target.attachToTarget", targetId=target, flatten=True)["sessionId"]
        for domain in ("Page", "Runtime", "Log"):
            tools.send(f"{domain}.enable", session)
        tools.send("Page.navigate", session, url=report.page.as_uri())
        tools.wait_for("Page.loadEventFired")

        def evaluate(expression: str):
            return tools.send("Runtime.evaluate", session, expression=expression, returnByValue=True)["result"]["value"]

        images = evaluate("Array.from(document.images).map(i => i.complete && i.naturalWidth > 0)")
        assert len(images) == len(report.figures) + 1 and all(images)  # every figure, and the GIF
        assert evaluate("document.querySelectorAll('figcaption').length") == len(report.figures)
        frame = "[document.getElementById('map').toDataURL(), document.getElementById('step-label').textContent]"
        before = evaluate(frame)
        after = evaluate(f"(() => {{ const s = document.getElementById('step'); s.value = {step}; "
                         f"s.dispatchEvent(new Event('input')); return {frame}; }})()")
        table = evaluate("Array.from(document.querySelectorAll('#occupancy-table tbody tr'))"
                         ".map(r => Number(r.cells[1].textContent))")
        assert not tools.errors(), tools.errors()
    assert before[1] == f"step 0 of {STEPS}" and after[1] == f"step {step} of {STEPS}"
    assert before[0] != after[0]  # the map redrew
    np.testing.assert_allclose(table, expected, atol=0.006)  # the occupancy shown at that step

