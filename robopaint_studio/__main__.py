"""``python -m robopaint_studio``: the same as the ``robopaint-studio`` command."""

import sys

from .cli import main

if __name__ == "__main__":
    sys.exit(main())
