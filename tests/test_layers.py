"""Lower layers never import higher ones (docs/architecture.md)."""

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "topovln"
ORDER = [
    "world",
    "sim",
    "expert",
    "maps",
    "language",
    "data",
    "viz",
    "envs",
    "modules",
    "policies",
    "train",
    "evaluate",
]
BASE = {
    "keys",
    "io",
    "errors",
    "presets",
    "devices",
    "collectors",
    "distributed",
}  # anything may import these
SERVICES = {"recipes", "tracking"}  # configs and run logging, for the training and evaluation loops
TOP = {"jobs", "bench", "commands", "cli"}


def _imports(path: Path) -> set[str]:
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
        elif isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
    return {n.split(".")[1] for n in names if n.startswith("topovln.") and n.count(".") >= 1}


def test_no_layer_imports_a_higher_one():
    bad = []
    for path in PACKAGE.rglob("*.py"):
        rel = path.relative_to(PACKAGE)
        layer = rel.parts[0].removesuffix(".py")
        if layer not in ORDER:
            continue
        for target in _imports(path):
            if target in BASE or target == layer:
                continue
            if target in SERVICES and layer in ("train", "evaluate"):
                continue
            if target in TOP | SERVICES or ORDER.index(target) > ORDER.index(layer):
                bad.append(f"{rel} imports topovln.{target}")
    assert not bad, "\n".join(sorted(bad))
