"""The layout's rules, checked on the code's own imports (the README's Design section).

* No layer imports upward: ``local`` (the engine) imports neither ``selection``
  nor ``schemes``; ``selection`` does not import ``schemes``; no numerical
  module imports a face (estimator, transformer, frames, cli).
* The numerical core imports neither scikit-learn nor pandas.
"""

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "sph3learn"
FACES = {
    "estimator", "transformer", "frames", "cli", "fields", "xarray", "pysindy", "dask",
    "model_selection",
}  # fmt: skip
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
            if node.level:
                base = parts[: len(parts) - node.level]
                if path.name == "__init__.py":
                    base = parts[: len(parts) - node.level + 1]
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
    faces = {n for n in names if n.startswith("sph3learn.") and n.split(".")[1] in FACES}
    assert not faces, faces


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
