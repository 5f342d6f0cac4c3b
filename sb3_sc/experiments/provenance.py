"""Which code a result was measured with: the commit of the checkout and whether its code had changes.
Every job and study records it, and every report names it, with :func:`revision_label`."""

from __future__ import annotations

import hashlib
import os
import subprocess
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import sb3_sc


def git_revision(root: str | os.PathLike | None = None) -> dict[str, Any]:
    """``{"commit", "dirty", "version"}`` of the checkout at ``root`` (default: sb3_sc's own): dirty when its
    tracked code differs from the commit; ``version`` is sb3_sc's release. Outside a checkout (an installed
    release) the commit is None and the tree clean; where git cannot read the checkout (git missing, or it refuses
    the folder's owner) both are None: nobody can tell which code ran.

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
    commit = git("rev-parse", "HEAD") if changes is not None else None
    in_checkout = any((folder / ".git").exists() for folder in (cwd, *cwd.parents))
    dirty = bool(changes) if changes is not None else (None if in_checkout else False)
    return {"commit": commit, "dirty": dirty, "version": sb3_sc.__version__}


def revision_label(revision: Mapping[str, Any]) -> str:
    """A revision (any mapping with ``commit`` and ``dirty``) as a report names it: the short commit, the release
    (``sb3_sc 0.3.0``) of one outside a checkout, ``unknown`` where neither was recorded, and ``(uncommitted
    changes)`` after a dirty one."""
    release = f"sb3_sc {revision['version']}" if revision.get("version") and revision.get("dirty") is False else None
    commit = (revision.get("commit") or "")[:10] or release or "unknown"
    return commit + (" (uncommitted changes)" if revision.get("dirty") else "")


def file_digest(path: str | os.PathLike) -> str:
    """The first 12 hex digits of a file's SHA-256: which saved model (or any file) a result came from."""
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()[:12]
