"""``python -m robopaint_studio.cli``: the command line (as ``robopaint-studio``)."""

import sys

from . import main

sys.exit(main())
