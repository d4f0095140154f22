"""Subprocess entry point: ``python worker.py '<json task>'`` prints one JSON line."""

from __future__ import annotations

import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from evaluate import run_task  # noqa: E402


def main(arg: str) -> None:
    """Run one benchmark case, or one target (``{"target": name, "kwargs": {...}}``)."""
    task = json.loads(arg)
    if "target" in task:
        from targets import TASKS

        result = TASKS[task["target"]](**task["kwargs"])
    else:
        result = run_task(task)
    print(json.dumps(result, default=float), flush=True)


if __name__ == "__main__":
    main(sys.argv[1])
