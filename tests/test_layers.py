"""The layout's rules, checked on the code's own imports (the README's Design section).

* No layer imports upward: ``local`` (the engine) imports neither ``selection``
  nor ``schemes``; ``selection`` does not import ``schemes``; no numerical
  module imports a face (estimator, transformer, frames, cli) or the
  many-series engine (``batch``).
* The numerical core imports neither scikit-learn nor pandas.
* The many-series engine (``batch``) is face-neutral: it imports no pandas and,
  of the faces, only the estimator it fits with; the faces that fit many series
  (frames, cli) call it.
"""

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "sph3learn"
FACES = {
    "estimator", "transformer", "frames", "cli", "fields", "xarray", "pysindy", "dask",
    "model_selection",
}  # fmt: skip
ENGINE = "batch"
"""The many-series engine: above the numerical core, beside the faces, none of them."""
CORE = ("local", "selection", "schemes", "kernels", "particles", "parallel", "_params")
LOWER = {"local": {"selection", "schemes"}, "selection": {"schemes"}}


def imports(path: Path) -> set[str]:
    """Dotted names a module imports, relative imports resolved to ``sph3learn.*``."""
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:  # a package's __init__ counts as a module inside it
                base = parts[: len(parts) - node.level]
                module = ".".join(base + ((node.module,) if node.module else ()))
            else:
                module = node.module or ""
            out.add(module)
            out.update(f"{module}.{alias.name}" for alias in node.names)
    return out


def core_modules():
    for name in CORE:
        target = PACKAGE / name
        yield from sorted(target.rglob("*.py")) if target.is_dir() else [target.with_suffix(".py")]


@pytest.mark.parametrize("path", list(core_modules()), ids=lambda p: str(p.relative_to(PACKAGE)))
def test_core_imports_no_face_and_no_sklearn_or_pandas(path):
    names = imports(path)
    assert not {n for n in names if n.split(".")[0] in ("sklearn", "pandas")}, names
    faces = {
        n for n in names if n.startswith("sph3learn.") and n.split(".")[1] in FACES | {ENGINE}
    }  # fmt: skip
    assert not faces, faces


def test_the_many_series_engine_imports_no_pandas_no_sklearn_and_no_face():
    """It fits through the model (issue 25): a worker process imports neither."""
    names = imports(PACKAGE / f"{ENGINE}.py")
    assert not {n for n in names if n.split(".")[0] in ("pandas", "sklearn")}, names
    faces = {n.split(".")[1] for n in names if n.startswith("sph3learn.")} & FACES
    assert not faces, faces
    for face in ("frames.py", "cli/run.py"):  # the pandas face and the CLI fit through it
        assert f"sph3learn.{ENGINE}" in imports(PACKAGE / face), face


@pytest.mark.parametrize("layer", sorted(LOWER))
def test_no_layer_imports_upward(layer):
    for path in sorted((PACKAGE / layer).rglob("*.py")):
        up = {
            n for n in imports(path)
            if n.startswith("sph3learn.") and n.split(".")[1] in LOWER[layer]
        }  # fmt: skip
        assert not up, (path.name, up)


def test_the_checker_sees_relative_imports():
    names = imports(PACKAGE / "local" / "anchored.py")
    assert "sph3learn.local.windows" in names and "sph3learn.local.basis" in names


def test_the_transformer_does_not_import_the_pandas_face():
    names = imports(PACKAGE / "transformer.py")
    assert not {n for n in names if n.startswith("sph3learn.frames")}, names


OPTIONAL = {"dask", "distributed", "xarray", "pysindy", "tqdm", "zarr", "pyarrow", "matplotlib"}
"""Packages of the optional extras: only their own face modules import them at the top."""
OWNERS = {"dask": ("dask",), "xarray": ("xarray.py",), "pysindy": ("pysindy.py",)}


def top_level_imports(path: Path) -> set[str]:
    names = set()
    for node in ast.parse(path.read_text()).body:
        if isinstance(node, ast.Import):
            names.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and not node.level and node.module:
            names.add(node.module.split(".")[0])
    return names


def test_optional_packages_are_imported_only_by_their_faces():
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE).parts
        allowed = {pkg for pkg, owners in OWNERS.items() if rel[0] in owners}
        if "dask" in allowed:
            allowed |= {"distributed", "zarr", "pyarrow"}
        extra = (top_level_imports(path) & OPTIONAL) - allowed
        assert not extra, (str(path.relative_to(PACKAGE)), extra)


# The import graph: no cycle, counting imports inside functions and under TYPE_CHECKING.
# A cycle hidden that way still ties two modules into one (neither can change or be read
# alone), so it is refused like a top-level one.

ALLOWED_CYCLE_EDGES: frozenset[tuple[str, str]] = frozenset()
"""Edges ``(importer, imported)`` tolerated on a cycle until a file owned elsewhere
changes, each with a comment naming the change.  Empty: the package is acyclic (issue 25
broke ``schemes.columns -> schemes.corrected`` under TYPE_CHECKING and
``schemes.diagnostics <-> schemes.intervals`` by in-function imports)."""


def module_name(path: Path) -> str:
    """``sph3learn.schemes.columns`` for ``schemes/columns.py``; a package for its __init__."""
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def module_imports(source: str, name: str, is_package: bool, known: set[str]) -> set[str]:
    """The ``known`` modules that module ``name`` imports anywhere in ``source``.

    ``from M import a`` imports the module ``M.a`` when there is one, else ``M``
    (a name defined in ``M``); relative imports are resolved against ``name``.
    """
    package = name if is_package else name.rpartition(".")[0]
    out = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            out.update(alias.name for alias in node.names if alias.name in known)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module or ""
            for alias in node.names:
                if f"{module}.{alias.name}" in known:
                    out.add(f"{module}.{alias.name}")
                elif module in known:
                    out.add(module)
    out.discard(name)
    return out


def import_graph() -> dict[str, set[str]]:
    """Every package module and the package modules it imports."""
    paths = {module_name(path): path for path in sorted(PACKAGE.rglob("*.py"))}
    known = set(paths)
    return {
        name: module_imports(path.read_text(), name, path.name == "__init__.py", known)
        for name, path in paths.items()
    }


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    found = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        for other in sorted(graph[node]):
            if other not in index:
                visit(other)
                low[node] = min(low[node], low[other])
            elif other in stack:
                low[node] = min(low[node], index[other])
        if low[node] == index[node]:
            component = []
            while True:
                other = stack.pop()
                component.append(other)
                if other == node:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return found


def test_the_cycle_finder_sees_in_function_and_type_checking_imports():
    known = {"p", "p.a", "p.b", "p.c"}
    hidden = "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from .b import B\n"
    lazy = "def f():\n    from . import c\n    from .a import g\n"
    assert module_imports(hidden, "p.a", False, known) == {"p.b"}
    assert module_imports(lazy, "p.b", False, known) == {"p.c", "p.a"}
    assert module_imports("from .. import a\n", "p.c", True, known | {"p.c.d"}) == {"p.a"}
    graph = {"p": set(), "p.a": {"p.b"}, "p.b": {"p.c", "p.a"}, "p.c": set()}
    assert cycles(graph) == [["p.a", "p.b"]]


def test_the_package_import_graph_is_acyclic():
    graph = import_graph()
    assert "sph3learn.schemes.corrected" in graph["sph3learn.schemes.intervals"]
    for importer, imported in ALLOWED_CYCLE_EDGES:
        graph[importer].discard(imported)
    assert cycles(graph) == []
