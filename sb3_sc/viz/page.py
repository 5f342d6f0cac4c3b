"""A static page of figures and an occupancy explorer: one HTML file, images and data inlined (base64
PNG/GIF, JSON), plain JavaScript, no server and no external asset."""

from __future__ import annotations

import base64
import html
import json
import os
import string
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from sb3_sc.common.io import atomic_path
from sb3_sc.viz.figures import Figure
from sb3_sc.viz.occupancy import OccupancyAnimation
from sb3_sc.viz.plane import Plane

if TYPE_CHECKING:
    from sb3_sc.sctd3 import SCTD3


@dataclass
class Explorer:
    """The occupancy explorer's data: at every step of a zero-shot episode, where the agent is and the
    discounted time psi(s_t, pi(s_t; w); w) it predicts in each cluster (the paper's animated figure 11b).

    :param trajectory: (T + 1, obs_dim) the episode
    :param task_vector: (d,) its task w
    :param occupancy: (T + 1, d) psi at each step
    :param positions: (T + 1, 2) the agent's place on the plane, scaled to the unit square
    :param points: (n, 2) the plane's states, scaled to the unit square
    :param clusters: (n,) their clusters
    :param cell: (width, height) of a maze cell in the unit square (robots: a dot's)
    :param maze: whether the plane is a maze (cells on black walls) or an embedding (dots)
    :param horizon: 1 / (1 - gamma), the total discounted time
    """

    trajectory: np.ndarray
    task_vector: np.ndarray
    occupancy: np.ndarray
    positions: np.ndarray
    points: np.ndarray
    clusters: np.ndarray
    cell: tuple[float, float]
    maze: bool
    horizon: float

    @classmethod
    def of(cls, model: SCTD3, plane: Plane, trajectory: np.ndarray, task_vector: np.ndarray) -> Explorer:
        """The explorer of ``trajectory`` (an episode of ``task_vector``) on ``plane``.

        :param model: a clustered SCTD3
        """
        x0, x1, y0, y1 = plane.extent
        low, span = np.array([x0, y0]), np.array([x1 - x0, y1 - y0])
        cell = (1.0 / plane.free.shape[1], 1.0 / plane.free.shape[0]) if plane.free is not None else (0.012, 0.012)
        return cls(trajectory=trajectory, task_vector=np.asarray(task_vector),
                   occupancy=model.successor_clusters(trajectory, task=task_vector),
                   positions=(plane.locate(trajectory, model) - low) / span, points=(plane.xy - low) / span,
                   clusters=model.cluster(plane.states), cell=cell, maze=plane.maze,
                   horizon=1.0 / (1.0 - model.gamma))

    def payload(self, top: int = 5) -> dict[str, Any]:
        """What the page's script reads (rounded: 4 decimals for places, 2 for times)."""
        return {"occupancy": np.round(self.occupancy, 2).tolist(), "positions": np.round(self.positions, 4).tolist(),
                "points": np.round(self.points, 4).tolist(), "clusters": self.clusters.tolist(),
                "cell": list(self.cell), "maze": self.maze, "horizon": self.horizon, "top": top,
                "vmax": float(self.occupancy.max())}


_PAGE = string.Template("""<!doctype html>
<html lang="en">
<head>
<meta charset="utf-8">
<title>$title</title>
<style>
body { font-family: sans-serif; margin: 1.5em auto; max-width: 1150px; color: #222; padding: 0 1em; }
figure { margin: 1.5em 0; }
figure img { max-width: 100%; border: 1px solid #ddd; display: block; margin-bottom: .3em; }
figcaption { font-size: .9em; color: #444; }
#explorer { display: flex; gap: 1.5em; align-items: flex-start; flex-wrap: wrap; }
#occupancy-table th, #occupancy-table td { padding: 2px 8px; text-align: right; font-size: .9em; }
.bar { display: inline-block; height: 10px; background: #2a9d8f; }
</style>
</head>
<body>
<h1>$title</h1>
<p>$summary</p>
$explorer
<section id="figures">
<h2>Figures</h2>
$figures
</section>
</body>
</html>
""")

_EXPLORER = string.Template("""<section id="explorer-section">
<h2>Occupancy explorer</h2>
<p>Move the slider along the zero-shot trajectory: each cluster is coloured by the discounted time psi predicts
the agent will spend in it from that step on (yellow: most); the white dot is the agent, the red line its path so
far. The table lists the clusters of most predicted time.</p>
<p><input type="range" id="step" min="0" max="0" value="0" style="width: 360px"> <span id="step-label"></span></p>
<div id="explorer">
<canvas id="map" width="360" height="360"></canvas>
<table id="occupancy-table"><thead><tr><th>cluster</th><th>time (steps)</th><th></th></tr></thead>
<tbody></tbody></table>
</div>
</section>
<script type="application/json" id="explorer-data">$data</script>
<script>
(function () {
  "use strict";
  const data = JSON.parse(document.getElementById("explorer-data").textContent);
  const canvas = document.getElementById("map"), ctx = canvas.getContext("2d");
  const slider = document.getElementById("step"), label = document.getElementById("step-label");
  const rows = document.querySelector("#occupancy-table tbody");
  const viridis = [[68, 1, 84], [59, 82, 139], [33, 145, 140], [94, 201, 98], [253, 231, 37]];
  const W = canvas.width, H = canvas.height;
  function colour(v) {
    const x = Math.max(0, Math.min(1, v)) * (viridis.length - 1), i = Math.min(Math.floor(x), viridis.length - 2);
    const c = viridis[i].map((a, k) => Math.round(a + (x - i) * (viridis[i + 1][k] - a)));
    return "rgb(" + c.join(",") + ")";
  }
  function place(p) { return [p[0] * W, (1 - p[1]) * H]; }
  function draw(t) {
    const psi = data.occupancy[t], cw = data.cell[0] * W, ch = data.cell[1] * H;
    ctx.fillStyle = data.maze ? "#000" : "#fff";
    ctx.fillRect(0, 0, W, H);
    data.points.forEach(function (p, i) {
      const xy = place(p);
      ctx.fillStyle = colour(psi[data.clusters[i]] / data.vmax);
      if (data.maze) {
        ctx.fillRect(xy[0] - cw / 2, xy[1] - ch / 2, cw + 0.5, ch + 0.5);
      } else {
        ctx.beginPath(); ctx.arc(xy[0], xy[1], 2.5, 0, 2 * Math.PI); ctx.fill();
      }
    });
    ctx.strokeStyle = "#e63946"; ctx.lineWidth = 2; ctx.beginPath();
    data.positions.slice(0, t + 1).forEach(function (p, k) {
      const xy = place(p);
      if (k) { ctx.lineTo(xy[0], xy[1]); } else { ctx.moveTo(xy[0], xy[1]); }
    });
    ctx.stroke();
    const here = place(data.positions[t]);
    ctx.fillStyle = "#fff"; ctx.strokeStyle = "#000"; ctx.lineWidth = 1.5;
    ctx.beginPath(); ctx.arc(here[0], here[1], 5, 0, 2 * Math.PI); ctx.fill(); ctx.stroke();
    label.textContent = "step " + t + " of " + (data.occupancy.length - 1);
    rows.replaceChildren();
    psi.map(function (v, c) { return [v, c]; }).sort(function (a, b) { return b[0] - a[0]; })
      .slice(0, data.top).forEach(function (vc) {
        const row = rows.insertRow(), bar = document.createElement("span");
        row.insertCell().textContent = vc[1];
        row.insertCell().textContent = vc[0].toFixed(2);
        bar.className = "bar";
        bar.style.width = Math.round(150 * vc[0] / data.horizon) + "px";
        row.insertCell().appendChild(bar);
      });
    canvas.dataset.step = String(t);
  }
  slider.max = String(data.occupancy.length - 1);
  slider.addEventListener("input", function () { draw(Number(slider.value)); });
  draw(0);
})();
</script>""")


def _data_uri(path: Path) -> str:
    kind = "gif" if path.suffix.lower() == ".gif" else "png"
    return f"data:image/{kind};base64,{base64.b64encode(path.read_bytes()).decode('ascii')}"


def _figure_html(figure: Figure) -> str:
    images = [figure.path] + ([figure.gif] if isinstance(figure, OccupancyAnimation) else [])
    caption = html.escape(figure.caption)
    tags = "\n".join(f'<img src="{_data_uri(Path(p))}" alt="{caption}">' for p in images)
    return f"<figure>\n{tags}\n<figcaption>{caption}</figcaption>\n</figure>"


def write_page(path: str | os.PathLike, figures: Sequence[Figure], explorer: Explorer | None = None,
               title: str = "Successor Clusters", summary: str = "") -> Path:
    """Write the page (atomically): the occupancy explorer (if given), then every figure with its caption.

    :param path: the HTML file (e.g. ``DIR/index.html``); it opens from disk, with nothing beside it
    :param summary: one paragraph under the title (plain text)
    """
    section = ""
    if explorer is not None:  # "</" would close the script element early
        section = _EXPLORER.substitute(data=json.dumps(explorer.payload()).replace("</", "<\\/"))
    page = _PAGE.substitute(title=html.escape(title), summary=html.escape(summary), explorer=section,
                            figures="\n".join(_figure_html(f) for f in figures))
    path = Path(path)
    with atomic_path(path) as tmp:
        tmp.write_text(page, encoding="utf-8")
    return path
