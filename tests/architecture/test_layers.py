"""The package layers written in docs/architecture.md hold: no module imports a package on a higher floor, and the
package import graph has no cycle. A new upward import fails here with a message naming it."""

import ast
import functools
import re
from pathlib import Path

from tests.paths import ROOT
PACKAGE = ROOT / "iid_pin"


def floors() -> dict:
    """package -> floor number, from the ``layers`` block of docs/architecture.md (bottom floor first)."""
    text = (ROOT / "docs" / "architecture.md").read_text(encoding="utf-8")
    block = re.search(r"```layers\n(.*?)```", text, re.S)
    assert block, "docs/architecture.md has no ```layers block"
    table = {}
    for number, line in enumerate(l for l in block.group(1).splitlines() if l.strip()):
        for name in line.split("#")[0].split():
            table[name] = number
    return table


def module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imported_modules(path: Path) -> list:
    """Every iid_pin module that ``path`` imports, at module level or inside functions."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    names = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            base = node.module
            names += [f"{base}.{a.name}" if base == "iid_pin" else base for a in node.names]
        elif isinstance(node, ast.Import):
            names += [a.name for a in node.names]
    return [n for n in names if n == "iid_pin" or n.startswith("iid_pin.")]


def package_of(module: str) -> str:
    """iid_pin.problem.build -> problem; iid_pin.cli -> cli; iid_pin (the root holds only the version) -> base."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 and not parts[1].startswith("__") else "base"   # iid_pin.__version__


@functools.cache
def import_edges() -> tuple:
    edges = []
    for path in sorted(PACKAGE.rglob("*.py")):
        source = module_name(path)
        edges += [(source, target) for target in imported_modules(path)]
    return tuple(edges)


def test_every_package_has_a_floor():
    table = floors()
    packages = {package_of(module_name(p)) for p in PACKAGE.rglob("*.py")}
    missing = sorted(packages - set(table))
    assert not missing, f"packages without a floor in docs/architecture.md: {missing}"


def upward_imports(edges: list, table: dict) -> list:
    """The edges that go up a floor, as readable lines."""
    return [f"{source} (floor {table[package_of(source)]}) imports {target} (floor {table[package_of(target)]})"
            for source, target in edges if table[package_of(target)] > table[package_of(source)]]


def test_no_import_goes_up_a_floor():
    upward = upward_imports(import_edges(), floors())
    assert not upward, "upward imports (see docs/architecture.md):\n" + "\n".join(upward)


def test_no_package_cycle():
    graph = {}
    for source, target in import_edges():
        a, b = package_of(source), package_of(target)
        if a != b:
            graph.setdefault(a, set()).add(b)

    def cycle_from(start):
        stack = [(start, [start])]
        while stack:
            node, path = stack.pop()
            for nxt in graph.get(node, ()):
                if nxt == start:
                    return path + [start]
                if nxt not in path:
                    stack.append((nxt, path + [nxt]))
        return None

    cycles = [c for c in (cycle_from(p) for p in graph) if c]
    assert not cycles, "package cycles: " + "; ".join(" -> ".join(c) for c in cycles)


def test_the_checks_catch_an_upward_import():
    """The rule as the tests apply it: problem importing sweep is caught, sweep importing problem is not."""
    table = floors()
    assert table["base"] == 0 and table["problem"] < table["sweep"] < table["cli"]
    edges = [("iid_pin.problem.spec", "iid_pin.sweep.study"), ("iid_pin.sweep.study", "iid_pin.problem.spec")]
    assert upward_imports(edges, table) == [
        f"iid_pin.problem.spec (floor {table['problem']}) imports iid_pin.sweep.study (floor {table['sweep']})"]
