"""The package's layers run one way: read from the source's imports (every import, in functions too)."""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "sb3_sc"
# bottom to top: a module imports from its own layer or the ones below
LAYERS = (
    ("sb3_sc.common",),
    ("sb3_sc.goal.reacher", "sb3_sc.features"),  # the parts of an agent
    ("sb3_sc.sctd3", "sb3_sc.goal", "sb3_sc.fb", "sb3_sc.exploration"),  # the algorithms
    ("sb3_sc.planning", "sb3_sc.evaluation", "sb3_sc.wrappers", "sb3_sc.pipeline", "sb3_sc.viz",
     "sb3_sc.experiments", "sb3_sc.zoo", "sb3_sc.cli", "sb3_sc.__main__", "sb3_sc"),  # what uses them
)


def modules() -> dict[str, Path]:
    found = {}
    for path in PACKAGE.rglob("*.py"):
        parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
        found[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return found


def imports() -> dict[str, set[str]]:
    """Module -> the sb3_sc modules it imports (``from package import module`` names the module)."""
    known = modules()
    edges: dict[str, set[str]] = {}
    for name, path in known.items():
        targets: set[str] = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                for alias in node.names:
                    sub = f"{node.module}.{alias.name}"
                    targets.add(sub if sub in known else node.module)
            elif isinstance(node, ast.Import):
                targets.update(alias.name for alias in node.names)
        edges[name] = {t for t in targets if t in known and t != name}
    return edges


def layer(module: str) -> int:
    """The layer of the longest prefix that names ``module``."""
    matches = [(len(prefix), i) for i, group in enumerate(LAYERS) for prefix in group
               if module == prefix or module.startswith(prefix + ".")]
    assert matches, f"{module} is in no layer"
    return max(matches)[1]


def test_every_import_goes_to_the_same_layer_or_below():
    upward = [f"{m} (layer {layer(m)}) imports {t} (layer {layer(t)})" for m, targets in imports().items()
              for t in sorted(targets) if layer(t) > layer(m)]
    assert not upward, "\n".join(upward)


def test_no_import_circle():
    edges, state, circles = imports(), {}, []

    def visit(module: str, path: list[str]) -> None:
        state[module] = "open"
        for target in sorted(edges[module]):
            if state.get(target) == "open":
                circles.append(" -> ".join([*path[path.index(target):], target]))
            elif target not in state:
                visit(target, [*path, target])
        state[module] = "done"

    for module in sorted(edges):
        if module not in state:
            visit(module, [module])
    assert not circles, "\n".join(circles)


def test_setup_cfg_ships_every_package():
    import configparser

    config = configparser.ConfigParser()
    config.read(PACKAGE.parent / "setup.cfg")
    listed = set(config["options"]["packages"].split())
    found = {".".join(p.parent.relative_to(PACKAGE.parent).parts) for p in PACKAGE.rglob("__init__.py")}
    assert found <= listed, f"setup.cfg's packages miss {sorted(found - listed)}: the wheel would lack them"
