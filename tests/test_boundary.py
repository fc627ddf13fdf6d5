"""The core's boundary: outside ``jacctl/`` code imports only what ``jacctl`` exports (and
the figure helpers of ``jacctl.plots``), never a ``_private`` core name."""

import ast
from pathlib import Path

import jacctl

ROOT = Path(__file__).resolve().parents[1]
OUTSIDE = ["plugins", "hands", "tasks", "examples", "bench"]
ALLOWED = {"jacctl", "jacctl.plots"}


def imports_of_the_core(path: Path):
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0 and (
                node.module == "jacctl" or node.module.startswith("jacctl.")):
            yield node.module, [a.name for a in node.names], node.lineno
        elif isinstance(node, ast.Import):
            for a in node.names:
                if a.name.startswith("jacctl."):
                    yield a.name, [], node.lineno


def test_plugins_use_only_the_public_core():
    bad = []
    for folder in OUTSIDE:
        for path in (ROOT / folder).rglob("*.py"):
            for module, names, line in imports_of_the_core(path):
                where = f"{path.relative_to(ROOT)}:{line}"
                if module not in ALLOWED:
                    bad.append(f"{where} imports {module}")
                bad += [f"{where} imports private {module}.{n}" for n in names
                        if n.startswith("_")]
                if module == "jacctl":
                    bad += [f"{where} imports {n}, not exported" for n in names
                            if n not in jacctl.__all__ and n != "__version__"]
    assert not bad, "\n".join(bad)


def test_the_checker_catches_a_private_import(tmp_path):
    f = tmp_path / "p.py"
    f.write_text("from jacctl.plots import _colored\nimport jacctl.loop\n")
    found = list(imports_of_the_core(f))
    assert ("jacctl.plots", ["_colored"], 1) in found and ("jacctl.loop", [], 2) in found
