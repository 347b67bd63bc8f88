"""The package's shape: DESIGN.md's layer order, no import cycles, modules and functions of a readable size.

Every import of the package's own modules is read from the source (module level and inside
functions alike), resolved to the module it names, and checked:

- no cycle between modules;
- no import that runs upward through the layer order (a layer imports only from the layers
  before it in ``LAYERS``, the foundation modules and itself; ``cli`` may import any layer);
- no module over ``MAX_MODULE_LINES`` lines, no function over ``MAX_FUNCTION_LINES`` lines;
- no module importing more than ``MAX_OWN_IMPORTS`` of the package's own modules (the foundation
  modules not counted), except those in ``IMPORT_EXCEPTIONS``, each with its reason.
"""

from __future__ import annotations

import ast
from collections.abc import Iterator
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: DESIGN.md's library layers, in order: each imports only from the ones before it.
LAYERS = ("layout", "io", "sim", "windows", "model", "drive", "control", "analysis", "jobs")
#: Modules below every layer: the root error types, the progress protocol, rotations, the version.
FOUNDATION = frozenset({"oscdata", "oscdata.errors", "oscdata.progress", "oscdata.rotation"})
MAX_MODULE_LINES = 500
MAX_FUNCTION_LINES = 80
MAX_OWN_IMPORTS = 6
#: module → why it may import more than MAX_OWN_IMPORTS of the package's modules
IMPORT_EXCEPTIONS: dict[str, str] = {
    "oscdata.cli.main": "the command line's root registers every command group",
    "oscdata.jobs.walk": "a walking deployment wires the model, its drive analysis, the expert warm-up, the "
                         "latent walker and its injection and tracking, the simulator, the metrics and the run log",
    "oscdata.jobs.generate": "dataset generation wires both robots' rollouts and configs, the worker pool, the "
                             "dataset builder, the episode writer, hashing and the quality metrics",
    "oscdata.jobs.reach": "a reach deployment wires the planner, the joint-controlled environment and its config, "
                          "the arm rollout, the metrics and the run logs",
}


def _modules() -> dict[str, Path]:
    """Every module of the distribution by its import name (``cli/`` ships as ``oscdata.cli``)."""
    out: dict[str, Path] = {}
    for base, prefix in ((ROOT / "oscdata", "oscdata"), (ROOT / "cli", "oscdata.cli")):
        for path in sorted(base.rglob("*.py")):
            parts = list(path.relative_to(base).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join([prefix, *parts])] = path
    return out


MODULES = _modules()


def _is_package(name: str) -> bool:
    return MODULES[name].name == "__init__.py"


def _resolve(module: str, node: ast.ImportFrom) -> str:
    if node.level == 0:
        return node.module or ""
    base = module.split(".")
    if not _is_package(module):
        base = base[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def _own(name: str) -> str | None:
    """The package module ``name`` refers to (the longest known prefix), or None if not ours."""
    parts = name.split(".")
    while parts:
        candidate = ".".join(parts)
        if candidate in MODULES:
            return candidate
        parts.pop()
    return None


def imports_of(module: str) -> set[str]:
    """The package's own modules that ``module`` imports anywhere in its source."""
    tree = ast.parse(MODULES[module].read_text())
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if (own := _own(alias.name)) is not None:
                    found.add(own)
        elif isinstance(node, ast.ImportFrom):
            target = _resolve(module, node)
            for alias in node.names:
                # ``from pkg import sub`` imports the submodule when there is one
                own = _own(f"{target}.{alias.name}") if f"{target}.{alias.name}" in MODULES else _own(target)
                if own is not None:
                    found.add(own)
    found.discard(module)
    return found


GRAPH = {m: imports_of(m) for m in MODULES}


def layer_of(module: str) -> int:
    """Position in the layer order: -1 for the foundation, len(LAYERS) for the command line."""
    if module in FOUNDATION:
        return -1
    parts = module.split(".")
    if parts[1] == "cli":
        return len(LAYERS)
    if parts[1] in LAYERS:
        return LAYERS.index(parts[1])
    raise AssertionError(f"{module} belongs to no layer of DESIGN.md; add it to one (or to FOUNDATION)")


def _cycles() -> Iterator[list[str]]:
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(m: str) -> Iterator[list[str]]:
        state[m] = 1
        stack.append(m)
        for n in sorted(GRAPH[m]):
            if state.get(n) == 1:
                yield stack[stack.index(n):] + [n]
            elif n not in state:
                yield from visit(n)
        stack.pop()
        state[m] = 2

    for m in sorted(GRAPH):
        if m not in state:
            yield from visit(m)


def test_every_module_is_in_a_layer() -> None:
    for m in MODULES:
        layer_of(m)


def test_no_import_cycles() -> None:
    cycles = [" -> ".join(c) for c in _cycles()]
    assert not cycles, "import cycles:\n" + "\n".join(cycles)


def test_no_import_runs_upward() -> None:
    bad = []
    for m, deps in GRAPH.items():
        for d in deps:
            if m.startswith("oscdata.") and d in FOUNDATION:
                continue
            if m in FOUNDATION and d in FOUNDATION:
                continue
            if layer_of(d) > layer_of(m):
                bad.append(f"{m} imports {d}")
    assert not bad, "imports against the layer order:\n" + "\n".join(sorted(bad))


def test_modules_and_functions_are_short() -> None:
    long_modules, long_functions = [], []
    for m, path in MODULES.items():
        text = path.read_text()
        n = len(text.splitlines())
        if n > MAX_MODULE_LINES:
            long_modules.append(f"{m}: {n} lines")
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                length = (node.end_lineno or node.lineno) - node.lineno + 1
                if length > MAX_FUNCTION_LINES:
                    long_functions.append(f"{m}.{node.name} (line {node.lineno}): {length} lines")
    assert not long_modules and not long_functions, "\n".join(long_modules + long_functions)


def test_modules_import_few_of_their_own() -> None:
    heavy = []
    for m, deps in GRAPH.items():
        own = sorted(d for d in deps if d not in FOUNDATION)
        if len(own) > MAX_OWN_IMPORTS and m not in IMPORT_EXCEPTIONS:
            heavy.append(f"{m} imports {len(own)}: {', '.join(own)}")
    assert not heavy, "\n".join(heavy)


@pytest.mark.parametrize("module", sorted(IMPORT_EXCEPTIONS))
def test_import_exceptions_are_still_needed(module: str) -> None:
    own = [d for d in GRAPH[module] if d not in FOUNDATION]
    assert len(own) > MAX_OWN_IMPORTS, f"{module} no longer needs its exception ({len(own)} imports)"


def test_readme_layout_table_matches_the_tree() -> None:
    readme = (ROOT / "README.md").read_text()
    section = readme.split("### Layout of the code", 1)[1].split("\n### ", 1)[0]
    rows = [line.split("|")[1].strip().strip("`") for line in section.splitlines()
            if line.startswith("| `")]
    listed = {r.rstrip("/") for r in rows}
    packages = {f"oscdata/{p.name}" for p in (ROOT / "oscdata").iterdir()
                if p.is_dir() and (p / "__init__.py").is_file()}
    for sub in sorted((ROOT / "oscdata" / "io").iterdir()):
        if sub.is_dir() and (sub / "__init__.py").is_file():
            packages.add(f"oscdata/io/{sub.name}")
    missing = sorted(packages - listed)
    stale = sorted(p for p in listed if p.startswith("oscdata/") and not (ROOT / p).is_dir())
    assert not missing and not stale, f"README layout table: missing {missing}, not in the tree {stale}"
