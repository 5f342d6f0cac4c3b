"""Which code a result was measured with: the commit of the checkout and whether its code had changes.
Every job and study records it, and every report names it, with :func:`revision_label`."""

from __future__ import annotations

import hashlib
import os
import subprocess
from collections.abc import Mapping
from pathlib import Path
from typing import Any


def git_revision(root: str | os.PathLike | None = None) -> dict[str, Any]:
    """``{"commit", "dirty"}`` of the checkout at ``root`` (default: sb3_sc's own; commit None outside one):
    dirty when its tracked code differs from the commit.

    ``results/`` is left out of the comparison: the runner and the studies write their tables there, so a
    tree is not "dirty" for the next job because the last one updated a report.
    """
    cwd = Path(__file__).resolve().parents[2] if root is None else Path(root)

    def git(*args: str) -> str | None:
        try:
            return subprocess.run(["git", *args], cwd=cwd, capture_output=True, text=True, check=True).stdout.strip()
        except (OSError, subprocess.CalledProcessError):
            return None

    changes = git("status", "--porcelain", "--untracked-files=no", "--", ".", ":(exclude)results")
    return {"commit": git("rev-parse", "HEAD"), "dirty": bool(changes)}


def revision_label(revision: Mapping[str, Any]) -> str:
    """A revision (any mapping with ``commit`` and ``dirty``) as a report names it: the short commit,
    ``unknown`` where none was recorded, and ``(uncommitted changes)`` after a dirty one."""
    commit = (revision.get("commit") or "unknown")[:10]
    return commit + (" (uncommitted changes)" if revision.get("dirty") else "")


def file_digest(path: str | os.PathLike) -> str:
    """The first 12 hex digits of a file's SHA-256: which saved model (or any file) a result came from."""
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()[:12]
