"""Print the package's import graph, its loops and its reach-ins, and the lines per module.

    python scripts/import_graph.py            # packages -> packages, loops, reach-ins, long modules
    python scripts/import_graph.py --modules  # module -> module edges as well
    python scripts/import_graph.py --check    # exit 1 if there is a loop or a reach-in

Every import counts, the ones inside functions included: a loop hidden in a function is still a loop.
A reach-in is a name with a leading underscore taken from another module (``from x import _y``,
``x._y``), or a private module (``_x.py``) imported from outside its own package. A line that says
``# private-api: <why>`` uses a third-party library's private name on purpose (it lacks a public one): such
lines are listed apart, not counted as reach-ins.
"""

from __future__ import annotations

import argparse
import ast
import sys
from collections import defaultdict
from pathlib import Path

PACKAGE = "robopaint_studio"
LONG_MODULE_LINES = 400
#: Underscored names that are public by convention (``os._exit``, the namedtuple methods).
PUBLIC_UNDERSCORED = {"_exit", "_replace", "_asdict", "_fields", "_make", "_field_defaults"}


def module_name(path: Path, root: Path) -> str:
    parts = list(path.relative_to(root).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def resolve(current: str, is_package: bool, level: int, target: str | None) -> str:
    if level == 0:
        return target or ""
    base = current.split(".")
    if not is_package:
        base = base[:-1]
    if level > 1:
        base = base[: -(level - 1)]
    return ".".join(base + ([target] if target else []))


def collect(root: Path, folder: str = PACKAGE) -> tuple[dict[str, set[str]], list[str], dict[str, int]]:
    """Module edges (first-party only), reach-ins and lines per module of ``folder`` (the package, or tests)."""
    modules = {module_name(p, root): p for p in sorted((root / PACKAGE).rglob("*.py"))}
    scanned = modules if folder == PACKAGE else {module_name(p, root): p for p in sorted((root / folder).rglob("*.py"))}
    edges: dict[str, set[str]] = defaultdict(set)
    reach_ins: list[str] = []
    lines: dict[str, int] = {}

    def known(name: str) -> str | None:
        while name:
            if name in modules:
                return name
            name = name.rpartition(".")[0]
        return None

    for name, path in scanned.items():
        source = path.read_text()
        reach_ins.extend(f"{name}: {r}" for r in attribute_reach_ins(ast.parse(source), source.splitlines()))
        lines[name] = source.count("\n")
        tree = ast.parse(source)
        is_package = path.name == "__init__.py"
        aliases: dict[str, str] = {}
        for node in ast.walk(tree):
            imported: list[tuple[str, str | None]] = []
            if isinstance(node, ast.Import):
                for alias in node.names:
                    imported.append((alias.name, None))
                    if alias.asname:
                        aliases[alias.asname] = alias.name
            elif isinstance(node, ast.ImportFrom):
                base = resolve(name, is_package, node.level, node.module)
                for alias in node.names:
                    sub = f"{base}.{alias.name}"
                    imported.append((sub if sub in modules else base, alias.name))
                    if sub in modules:
                        aliases[alias.asname or alias.name] = sub
            for target, taken in imported:
                if not target.startswith(PACKAGE):
                    continue
                owner = known(target)
                if owner is None or owner == name:
                    continue
                edges[name].add(owner)
                if taken and taken.startswith("_") and not taken.startswith("__"):
                    reach_ins.append(f"{name}: from {owner} import {taken}")
                private = [p for p in owner.split(".") if p.startswith("_") and not p.startswith("__")]
                home = owner.rpartition(".")[0]  # the private module's package: its __init__ and modules may
                if private and not (name == home or name.startswith(home + ".")):
                    reach_ins.append(f"{name}: imports private module {owner}")
        for node in ast.walk(tree):
            if (
                isinstance(node, ast.Attribute)
                and isinstance(node.value, ast.Name)
                and node.value.id in aliases
                and node.attr.startswith("_")
                and not node.attr.startswith("__")
            ):
                reach_ins.append(f"{name}: {aliases[node.value.id]}.{node.attr}")
    return edges, sorted(set(reach_ins)), lines


def attribute_reach_ins(tree: ast.Module, lines: list[str]) -> list[str]:
    """``obj._name`` where ``obj`` is not ``self``/``cls`` and this module never defines ``_name`` itself."""
    own: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            own.add(node.name)
        elif isinstance(node, ast.Name) and isinstance(node.ctx, ast.Store):
            own.add(node.id)
        elif isinstance(node, ast.Attribute) and isinstance(node.ctx, ast.Store):
            own.add(node.attr)
        elif isinstance(node, ast.arg):
            own.add(node.arg)
    found = []
    for node in ast.walk(tree):
        if (
            isinstance(node, ast.Attribute)
            and node.attr.startswith("_")
            and not node.attr.startswith("__")
            and node.attr not in own
            and node.attr not in PUBLIC_UNDERSCORED
            and not (isinstance(node.value, ast.Name) and node.value.id in ("self", "cls"))
            and "# private-api:" not in lines[node.lineno - 1]
        ):
            found.append(f"line {node.lineno}: .{node.attr} of {ast.unparse(node.value)}")
    return found


def package_of(module: str) -> str:
    parts = module.split(".")
    return ".".join(parts[:2]) if len(parts) > 1 else module


def strongly_connected(graph: dict[str, set[str]]) -> list[list[str]]:
    """Tarjan's algorithm; returns the components with more than one member (the loops)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []
    counter = 0
    nodes = set(graph) | {t for targets in graph.values() for t in targets}
    sys.setrecursionlimit(10_000)

    def visit(node: str) -> None:
        nonlocal counter
        index[node] = low[node] = counter
        counter += 1
        stack.append(node)
        on_stack.add(node)
        for target in graph.get(node, ()):
            if target not in index:
                visit(target)
                low[node] = min(low[node], low[target])
            elif target in on_stack:
                low[node] = min(low[node], index[target])
        if low[node] == index[node]:
            component = []
            while True:
                member = stack.pop()
                on_stack.discard(member)
                component.append(member)
                if member == node:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for node in sorted(nodes):
        if node not in index:
            visit(node)
    return found


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--modules", action="store_true", help="print module -> module edges too")
    parser.add_argument("--check", action="store_true", help="exit 1 on a loop or a reach-in")
    parser.add_argument("--tests", action="store_true", help="only list the tests' reach-ins into the package")
    parser.add_argument("--root", type=Path, default=Path(__file__).resolve().parents[1])
    args = parser.parse_args()

    if args.tests:
        _, test_reach_ins, _ = collect(args.root, "tests")
        print(f"# tests' reach-ins (underscored names of the package or of objects): {len(test_reach_ins)}")
        for line in test_reach_ins:
            print("  " + line)
        return 1 if args.check and test_reach_ins else 0

    edges, reach_ins, lines = collect(args.root)
    private_api = [
        f"{path.relative_to(args.root)}:{number}"
        for path in sorted((args.root / PACKAGE).rglob("*.py"))
        for number, line in enumerate(path.read_text().splitlines(), 1)
        if "# private-api:" in line
    ]
    packages: dict[str, set[str]] = defaultdict(set)
    for source, targets in edges.items():
        for target in targets:
            if package_of(source) != package_of(target):
                packages[package_of(source)].add(package_of(target))

    print("# packages -> the packages they import")
    for source in sorted(set(map(package_of, lines))):
        targets = sorted(t.removeprefix(PACKAGE + ".") for t in packages.get(source, ()))
        print(f"{source.removeprefix(PACKAGE + '.') or PACKAGE:<12} -> {', '.join(targets) or '-'}")
    if args.modules:
        print("\n# modules -> modules")
        for source in sorted(edges):
            print(f"{source} -> {', '.join(sorted(edges[source]))}")

    package_loops = strongly_connected(packages)
    module_loops = strongly_connected(edges)
    print(f"\n# package loops: {len(package_loops)}")
    for loop in package_loops:
        print("  " + " <-> ".join(p.removeprefix(PACKAGE + ".") for p in loop))
    print(f"# module loops: {len(module_loops)}")
    for loop in module_loops:
        print("  " + " <-> ".join(m.removeprefix(PACKAGE + ".") for m in loop))
    print(f"# reach-ins (underscored names from other modules): {len(reach_ins)}")
    for line in reach_ins:
        print("  " + line)

    print(f"# lines using a third party's private API on purpose (# private-api:): {len(private_api)}")
    for line in private_api:
        print("  " + line)

    long_modules = sorted((n for n in lines if lines[n] > LONG_MODULE_LINES), key=lambda n: -lines[n])
    total = sum(lines.values())
    print(f"\n# modules over {LONG_MODULE_LINES} lines: {len(long_modules)} (of {len(lines)}, {total} lines in all)")
    for name in long_modules:
        print(f"  {lines[name]:5d}  {name}")
    return 1 if args.check and (package_loops or module_loops or reach_ins) else 0


if __name__ == "__main__":
    raise SystemExit(main())
