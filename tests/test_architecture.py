"""The layering rules, checked on the source of every module of ``ident`` and ``ident_service``.

Imports are read with :mod:`ast`, so an import inside a function (a lazy import) counts like
one at the top of the file:

- no import cycles between modules;
- nothing in ``ident`` imports ``ident_service`` or a web or database framework (but
  ``ident serve``, which starts the service, imports it and uvicorn), and ``typer`` only in
  ``ident/cli``;
- no private name imported from another package folder: a ``_x`` module serves the package
  that holds it (``ident/_kernels`` all of ``ident``, ``ident/simulate/_loop.py`` only
  ``ident/simulate``), a ``_x`` symbol the modules of its own folder (a ``_helper`` of
  ``ident/ingest/align.py`` the modules in ``ident/ingest/``, not those in ``ident/ingest/mcap/``);
- no function over 150 lines, except numba-compiled kernels;
- ``ruff format --check`` leaves every file as it is.
"""

from __future__ import annotations

import ast
import itertools
import subprocess
import sys
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
#: each checked import package and the folder that holds it
PACKAGES = {"ident": REPO / "ident", "ident_service": REPO / "service" / "ident_service"}
FRAMEWORKS = ("ident_service", "fastapi", "starlette", "sqlalchemy", "uvicorn")
SERVE_COMMAND = "ident.cli.serve"
MAX_FUNCTION_LINES = 150
NUMBA_DECORATORS = {"njit", "jit", "vectorize", "guvectorize", "cfunc", "stencil"}


@dataclass(frozen=True)
class Import:
    """One imported name: ``from <module> import <name>`` or ``import <module>``."""

    importer: str  # dotted module name of the importing file
    module: str  # dotted module imported from (absolute)
    name: str | None  # the symbol taken from it, None for ``import module``
    line: int
    function: str | None  # the enclosing function of a lazy import
    plugin: bool = False  # loaded by name at call time from a table (DYNAMIC_TABLES)

    @property
    def where(self) -> str:
        lazy = f", lazy in {self.function}()" if self.function else ""
        return f"{module_file(self.importer)}:{self.line}{lazy}"


@cache
def modules() -> dict[str, Path]:
    """Dotted name -> file, for every module of the checked packages."""
    found = {}
    for folder in PACKAGES.values():
        for path in sorted(folder.rglob("*.py")):
            parts = path.relative_to(folder.parent).with_suffix("").parts
            if parts[-1] == "__init__":
                parts = parts[:-1]
            found[".".join(parts)] = path
    return found


def module_file(name: str) -> str:
    return str(modules()[name].relative_to(REPO))


def is_package(name: str) -> bool:
    return modules()[name].name == "__init__.py"


def package_of(name: str) -> str:
    """The package a module's names live in: itself for a package, else its parent."""
    return name if is_package(name) else name.rpartition(".")[0]


_TREES: dict[str, ast.Module] = {}
"""Parsed modules by name (the self-check plants violations here)."""


def tree(name: str) -> ast.Module:
    if name not in _TREES:
        _TREES[name] = ast.parse(modules()[name].read_text(), filename=str(modules()[name]))
    return _TREES[name]


def _absolute(importer: str, node: ast.ImportFrom) -> str:
    if not node.level:
        return node.module or ""
    base = package_of(importer).split(".")
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


@cache
def imports(name: str) -> tuple[Import, ...]:
    """Every import of a module, those inside functions included."""
    found: list[Import] = []

    def visit(node: ast.AST, function: str | None) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef):
                visit(child, child.name if function is None else f"{function}.{child.name}")
                continue
            if isinstance(child, ast.Import):
                for alias in child.names:
                    found.append(Import(name, alias.name, None, child.lineno, function))
            elif isinstance(child, ast.ImportFrom):
                source = _absolute(name, child)
                for alias in child.names:
                    found.append(Import(name, source, alias.name, child.lineno, function))
            elif isinstance(child, ast.Call) and _imports_by_name(child):
                for module in dynamic_targets(name, child):
                    found.append(Import(name, module, None, child.lineno, function or "<module>",
                                        plugin=name in DYNAMIC_TABLES))  # fmt: skip
            visit(child, function)

    visit(tree(name), None)
    return tuple(found)


#: modules whose computed ``import_module`` names come from a table in another module: the
#: string constants of that module that name a checked module are what they may import. These
#: are plug-in loads (the compiled kernels' modules, loaded by name when a kernel is first
#: called, after every module is imported): checked like any import, but not edges of the
#: import-cycle graph (the kernels' modules import the numba set-up, which reads the loader's
#: cache folder)
DYNAMIC_TABLES = {
    "ident._kernels.aot": "ident._kernels.exports",  # the compiled kernels' modules
    "ident._kernels.build": "ident._kernels.exports",
}


def _imports_by_name(call: ast.Call) -> bool:
    """``import_module(...)``, ``importlib.import_module(...)`` or ``__import__(...)``."""
    func = call.func
    if isinstance(func, ast.Name):
        return func.id in ("import_module", "__import__")
    return isinstance(func, ast.Attribute) and func.attr == "import_module"


def dynamic_targets(name: str, call: ast.Call) -> list[str]:
    """The modules a dynamic import of module ``name`` may load.

    A literal name is itself; a computed one (``import_module(module)``,
    ``import_module(f"{__name__}.{module}")``) is resolved from the string values of the
    module's own tables (a dict or tuple at module level, e.g. a lazy loader's ``_HOME``),
    prefixed with the module's name for an f-string that starts with ``{__name__}.``, or from
    :data:`DYNAMIC_TABLES`. An import that resolves to nothing is an error: the checker
    cannot see where it goes.
    """
    if not call.args:
        raise AssertionError(f"{module_file(name)}:{call.lineno}: import_module without a name")
    arg = call.args[0]
    if isinstance(arg, ast.Constant) and isinstance(arg.value, str):
        return [arg.value]
    prefix = ""
    if isinstance(arg, ast.JoinedStr) and _starts_with_own_name(arg):
        prefix = f"{name}."
    table = tree(DYNAMIC_TABLES.get(name, name))
    strings = {
        node.value
        for top in table.body
        if isinstance(top, ast.Assign | ast.AnnAssign)
        for node in ast.walk(top)
        if isinstance(node, ast.Constant) and isinstance(node.value, str)
    }
    found = sorted(f"{prefix}{s}" for s in strings if f"{prefix}{s}" in modules())
    if not found:
        raise AssertionError(
            f"{module_file(name)}:{call.lineno}: a dynamic import whose module the architecture "
            "checks cannot resolve (a literal name, a module-level table of names, or "
            "DYNAMIC_TABLES)"
        )
    return found


def _starts_with_own_name(arg: ast.JoinedStr) -> bool:
    first = arg.values[0] if arg.values else None
    return (
        isinstance(first, ast.FormattedValue)
        and isinstance(first.value, ast.Name)
        and first.value.id == "__name__"
    )


def target(imp: Import) -> str | None:
    """The checked module an import loads (a submodule if the name is one), or None."""
    if imp.name is not None and f"{imp.module}.{imp.name}" in modules():
        return f"{imp.module}.{imp.name}"
    module = imp.module
    while module and module not in modules():
        module = module.rpartition(".")[0]  # ``import a.b.c`` of a checked ``a.b``
    return module or None


def import_graph() -> dict[str, dict[str, Import]]:
    """module -> {imported module: the first import line that makes the edge}."""
    graph: dict[str, dict[str, Import]] = {name: {} for name in modules()}
    for name in modules():
        for imp in imports(name):
            other = target(imp)
            if other is not None and other != name and not imp.plugin:
                graph[name].setdefault(other, imp)
    return graph


def strongly_connected(graph: dict[str, dict[str, Import]]) -> list[list[str]]:
    """Tarjan's algorithm: the components with more than one module."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    components: list[list[str]] = []

    def connect(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph[v]:
            if w not in index:
                connect(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                components.append(sorted(component))

    sys.setrecursionlimit(max(sys.getrecursionlimit(), 10 * len(graph)))
    for v in sorted(graph):
        if v not in index:
            connect(v)
    return sorted(components)


def cycle_in(component: list[str], graph: dict[str, dict[str, Import]]) -> list[str]:
    """One shortest cycle through the first module of a component (breadth-first)."""
    members = set(component)
    start = component[0]
    paths = {start: [start]}
    queue = [start]
    while queue:
        v = queue.pop(0)
        for w in sorted(graph[v]):
            if w == start:
                return [*paths[v], start]
            if w in members and w not in paths:
                paths[w] = [*paths[v], w]
                queue.append(w)
    raise AssertionError(f"no cycle through {start} in {component}")


def describe_cycle(cycle: list[str], graph: dict[str, dict[str, Import]]) -> str:
    steps = [f"  {a} -> {b}  ({graph[a][b].where})" for a, b in itertools.pairwise(cycle)]
    return " -> ".join(cycle) + "\n" + "\n".join(steps)


def test_no_import_cycles():
    graph = import_graph()
    cycles = [describe_cycle(cycle_in(c, graph), graph) for c in strongly_connected(graph)]
    assert not cycles, "import cycles (lazy imports count):\n" + "\n".join(cycles)


def test_ident_does_not_import_the_service_or_web_frameworks():
    bad = []
    for name in modules():
        if name.split(".")[0] != "ident":
            continue
        in_cli = name == "ident.cli" or name.startswith("ident.cli.")
        for imp in imports(name):
            top = imp.module.split(".")[0]
            if name == SERVE_COMMAND and top in ("ident_service", "uvicorn"):
                continue  # `ident serve` starts the service: the one command that may
            if top in FRAMEWORKS or (top == "typer" and not in_cli):
                bad.append(f"{imp.where}: {name} imports {imp.module}")
    assert not bad, "ident must not depend on the service, web or database frameworks:\n" + (
        "\n".join(bad)
    )


def _is_private(part: str) -> bool:
    return part.startswith("_") and not part.startswith("__")


def private_violation(imp: Import) -> str | None:
    """Why an import takes a private name from outside where it may be used, or None.

    A private module ``a.b._m`` (or package) serves the whole package ``a.b`` that holds it,
    subpackages included; a private symbol ``_x`` of a module serves only the modules of the
    same package folder.
    """
    parts = imp.module.split(".")
    if imp.name is not None and f"{imp.module}.{imp.name}" in modules():
        parts.append(imp.name)  # ``from package import _module``
        symbol = None
    else:
        symbol = imp.name
    for i, part in enumerate(parts):
        if _is_private(part):
            owner = ".".join(parts[:i])
            if imp.importer == owner or imp.importer.startswith(owner + "."):
                break
            return f"{'.'.join(parts[: i + 1])}, private to {owner}"
    if symbol is not None and _is_private(symbol):
        folder = package_of(".".join(parts))
        if package_of(imp.importer) != folder:
            return f"{'.'.join(parts)}.{symbol}, private to the modules of {folder}"
    return None


def test_no_private_name_is_imported_from_another_package():
    bad = []
    for name in modules():
        for imp in imports(name):
            if target(imp) is None:
                continue  # a third-party private name is the library's business
            if imp.plugin:
                continue  # the kernel registry loads the private kernel modules it lists
            why = private_violation(imp)
            if why is not None:
                bad.append(f"{imp.where}: {name} imports {why}")
    assert not bad, "private names used outside their package:\n" + "\n".join(bad)


def _decorator_names(node: ast.FunctionDef | ast.AsyncFunctionDef) -> list[list[str]]:
    names = []
    for decorator in node.decorator_list:
        expr = decorator.func if isinstance(decorator, ast.Call) else decorator
        parts = []
        while isinstance(expr, ast.Attribute):
            parts.append(expr.attr)
            expr = expr.value
        if isinstance(expr, ast.Name):
            parts.append(expr.id)
        names.append(parts[::-1])
    return names


def _numba_aliases(name: str) -> tuple[set[str], set[str]]:
    """Names a module binds to numba and to numba's compiling decorators (``njit``, ...)."""
    numba_modules, decorators = {"numba"}, set()
    for node in ast.walk(tree(name)):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name == "numba":
                    numba_modules.add(alias.asname or "numba")
        elif isinstance(node, ast.ImportFrom) and node.module == "numba":
            for alias in node.names:
                if alias.name in NUMBA_DECORATORS:
                    decorators.add(alias.asname or alias.name)
    return numba_modules, decorators


def _compiled(node: ast.FunctionDef | ast.AsyncFunctionDef, module: str) -> bool:
    numba_modules, numba_decorators = _numba_aliases(module)
    for parts in _decorator_names(node):
        if len(parts) == 1 and parts[0] in numba_decorators:
            return True
        if len(parts) >= 2 and parts[0] in numba_modules:
            return True
    return False


def test_no_function_over_150_lines():
    long = []
    for name in modules():
        for node in ast.walk(tree(name)):
            if not isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                continue
            lines = node.end_lineno - node.lineno + 1
            if lines > MAX_FUNCTION_LINES and not _compiled(node, name):
                long.append(f"{module_file(name)}:{node.lineno}: {node.name} is {lines} lines")
    assert not long, (
        f"functions over {MAX_FUNCTION_LINES} lines (numba kernels excepted):\n" + "\n".join(long)
    )


def test_the_formatter_is_clean():
    ruff = Path(sys.executable).parent / "ruff"
    if not ruff.is_file():
        pytest.fail(
            f"ruff not found at {ruff}: install the dev dependencies (pip install -e .[dev])"
        )
    result = subprocess.run(
        [str(ruff), "format", "--check", "."], cwd=REPO, capture_output=True, text=True
    )
    assert result.returncode == 0, (
        "ruff format would change files:\n" + result.stdout + (result.stderr)
    )


PLANTED = {
    "cycle": (
        "ident.diskcache",
        "from importlib import import_module\nimport_module('ident.api')\n",
    ),
    "framework": ("ident.limits", "import importlib\nimportlib.import_module('fastapi')\n"),
    "private": ("ident.limits", "__import__('ident.filtering._sos')\n"),
    "unresolved": ("ident.limits", "import importlib\nimportlib.import_module(NAME + 'x')\n"),
}
"""Planted violations, one per check: dynamic imports the checks must see."""


@pytest.mark.parametrize("kind", list(PLANTED))
def test_the_checks_see_planted_dynamic_imports(kind, monkeypatch):
    """The checker on a module with one planted violation finds it (or refuses to guess)."""
    name, source = PLANTED[kind]
    planted = ast.parse(tree(name).body and ast.unparse(tree(name)) + "\n" + source)
    monkeypatch.setitem(_TREES, name, planted)
    imports.cache_clear()
    try:
        if kind == "unresolved":
            with pytest.raises(AssertionError, match="cannot resolve"):
                imports(name)
            return
        found = [i for i in imports(name) if i.function == "<module>"]
        assert found, kind
        if kind == "cycle":
            graph = import_graph()
            assert any(name in c for c in strongly_connected(graph) if len(c) > 1)
        elif kind == "framework":
            with pytest.raises(AssertionError, match="must not depend"):
                test_ident_does_not_import_the_service_or_web_frameworks()
        else:
            with pytest.raises(AssertionError, match="private names"):
                test_no_private_name_is_imported_from_another_package()
    finally:
        imports.cache_clear()
