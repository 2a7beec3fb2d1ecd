"""Each tolerance is defined once, in bundleimpact/tolerances.py, and used."""

from __future__ import annotations

import ast
from pathlib import Path

import bundleimpact
from bundleimpact import tolerances

PACKAGE = Path(bundleimpact.__file__).parent


def _modules() -> list[Path]:
    return sorted(p for p in PACKAGE.rglob("*.py") if p.name != "tolerances.py")


def _assigned(path: Path) -> set[str]:
    names = set()
    for node in ast.parse(path.read_text()).body:
        targets = node.targets if isinstance(node, ast.Assign) else [getattr(node, "target", None)]
        names |= {t.id for t in targets if isinstance(t, ast.Name)}
    return names


def test_no_module_defines_a_tolerance_of_its_own():
    own = {p.relative_to(PACKAGE).as_posix(): sorted(n for n in _assigned(p) if n.endswith("_TOL"))
           for p in _modules()}
    assert {k: v for k, v in own.items() if v} == {}


def test_every_tolerance_is_documented_and_used():
    defined = sorted(n for n in _assigned(Path(tolerances.__file__)) if n.isupper())
    assert len(defined) >= 20
    source = Path(tolerances.__file__).read_text()
    for name in defined:
        after = source.split(f"\n{name} = ", 1)[1].split("\n", 2)
        assert after[1].startswith('"""'), f"{name} has no docstring"
    used = set()
    for path in _modules():
        for node in ast.walk(ast.parse(path.read_text())):
            used |= {node.id} if isinstance(node, ast.Name) else {node.name} if isinstance(node, ast.alias) else set()
    assert sorted(set(defined) - used) == []
