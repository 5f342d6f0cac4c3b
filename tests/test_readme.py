"""Every ```python block of README.md and of the docs pages runs: top to bottom in one namespace per page, as a
reader pastes them into one session, in a temporary folder, with the sizes cut down by :data:`SIZES`."""

import re
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from sb3_sc import OfflineDataset
from sb3_sc.features import FEATURE_LEARNERS

README = Path(__file__).resolve().parents[1] / "README.md"
DOCS = Path(__file__).resolve().parents[1] / "docs"
DOC_PAGES = sorted(p for p in DOCS.rglob("*.md") if "_build" not in p.parts and "```python" in p.read_text())

# README text -> its tiny stand-in. Plain substitution (the README stays as a reader would write it); each
# must occur in the README, so a rewritten example cannot silently run at full size.
SIZES = {
    "n_transitions=200_000": "n_transitions=2_500",
    "total_timesteps=30_000": "total_timesteps=10",
    "n_eval_episodes=10": "n_eval_episodes=1",
}


def python_blocks(text: str) -> list[tuple[int, str]]:
    """(first line number, code) of each ```python block of ``text``."""
    return [(text.count("\n", 0, m.start(1)) + 1, m.group(1))
            for m in re.finditer(r"^```python\n(.*?)^```$", text, flags=re.DOTALL | re.MULTILINE)]


def shrink(code: str) -> str:
    for full, tiny in SIZES.items():
        code = code.replace(full, tiny)
    return code


def test_sizes_are_in_the_readme():
    text = README.read_text()
    assert [full for full in SIZES if full not in text] == []


def test_readme_python_blocks_run(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path / "minari"))
    # What the README tells the reader to download: an ExORL folder (buffer/*.npz, no meta.json).
    walker = gym.make("SC/walker-v0")
    OfflineDataset.collect(walker, 300, seed=0, progress_bar=False).save(tmp_path / "datasets/walker/rnd")
    walker.close()
    (tmp_path / "datasets/walker/rnd/meta.json").unlink()

    blocks = python_blocks(README.read_text())
    assert len(blocks) >= 5
    namespace: dict = {"__name__": "__readme__"}
    for line, code in blocks:
        exec(compile(shrink(code), f"README.md, block at line {line}", "exec"), namespace)
    assert namespace["model"].task is not None and np.isfinite(namespace["mean_return"])


def test_the_docs_have_code_to_run():
    assert DOC_PAGES, "no docs page holds a python block"


@pytest.mark.parametrize("page", DOC_PAGES, ids=lambda p: str(p.relative_to(DOCS)))
def test_docs_python_blocks_run(page, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    registered = dict(FEATURE_LEARNERS)  # a page may register a feature learner: the next tests start without it
    namespace: dict = {"__name__": "__docs__"}
    try:
        for line, code in python_blocks(page.read_text()):
            exec(compile(shrink(code), f"{page.relative_to(DOCS)}, block at line {line}", "exec"), namespace)
    finally:
        FEATURE_LEARNERS.clear()
        FEATURE_LEARNERS.update(registered)


@pytest.mark.parametrize("text, expected", [
    ("a\n```python\nx = 1\n```\nb\n```bash\nls\n```\n```python\ny = 2\nz = 3\n```\n",
     [(3, "x = 1\n"), (10, "y = 2\nz = 3\n")]),
    ("```python\n```\n", [(2, "")]),
])
def test_python_blocks(text, expected):
    assert python_blocks(text) == expected
