"""Every code block of docs/recipes.md runs and passes its own asserts.

Python blocks run in order, one namespace per recipe (``##`` section); shell
blocks run with the installed ``sph3learn`` command first on PATH.  All in a
temporary directory, so the recipes' files never land in the checkout.
"""

import os
import re
import subprocess
import sys
import warnings
from pathlib import Path

import pytest

RECIPES = Path(__file__).resolve().parents[1] / "docs" / "recipes.md"
BLOCK = re.compile(r"```(python|bash)\n(.*?)```", re.S)


def sections() -> list[tuple[str, list[tuple[str, str]]]]:
    text = RECIPES.read_text()
    out = []
    for part in re.split(r"^## ", text, flags=re.M)[1:]:
        title = part.splitlines()[0].strip()
        out.append((title, BLOCK.findall(part)))
    return out


def test_every_recipe_has_code():
    found = sections()
    assert len(found) >= 4 and all(blocks for _, blocks in found), [t for t, _ in found]


@pytest.mark.parametrize("title,blocks", sections(), ids=[t for t, _ in sections()])
def test_recipe_runs(title, blocks, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    env = dict(os.environ, PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}")
    namespace: dict = {}
    for kind, code in blocks:
        if kind == "python":
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # recipes may warn (ends, noise); asserts decide
                exec(compile(code, f"{RECIPES.name}: {title}", "exec"), namespace)  # noqa: S102
        else:
            proc = subprocess.run(
                ["bash", "-euo", "pipefail", "-c", code],
                capture_output=True, text=True, env=env, check=False,
            )  # fmt: skip
            assert proc.returncode == 0, proc.stdout + proc.stderr
    if title.startswith("The command line"):
        text = (tmp_path / "levels_d3.csv").read_text().splitlines()
        assert text[0] == "date;level;level_d3"
        assert abs(float(text[4].split(";")[2]) - 6.0) < 1e-6
