"""``python -m sph3learn``: the command line of :mod:`sph3learn.cli`."""

import sys

from .cli import main

if __name__ == "__main__":
    sys.exit(main())
