"""`sb3-sc viz`: the figures of a saved model, a model without the parts a figure needs skipped."""

from sb3_sc import SCTD3
from sb3_sc.cli import main

MAZE = "SC/point_mass_maze-v0"
TINY = {"hidden_dim": 32, "branch_dim": 16, "encoder_hidden_dim": 32}


def test_viz_command(maze_dataset, tmp_path, capsys):
    maze_dataset.save(tmp_path / "data")
    for features in ("minpath", "laplacian"):
        SCTD3("MlpPolicy", MAZE, dataset=maze_dataset, features=features, n_clusters=8, latent_dim=4, batch_size=32,
              seed=0, policy_kwargs=TINY).learn(50).save(tmp_path / features)
    out = tmp_path / "viz"
    for path, what in ((tmp_path / "minpath.zip", ["values", "clusters"]), (tmp_path / "laplacian.zip", ["values"])):
        assert main(["viz", "--model", str(path), "--dataset", str(tmp_path / "data"), "--out", str(out),
                     "--what", *what, "--resolution", "10"]) == 0
    printed = capsys.readouterr().out
    assert "wrote 2 figures" in printed and "skipped values: no goal reacher" in printed
    assert (out / "value_map.png").exists() and (out / "clusters.png").exists() and (out / "index.html").exists()
