"""``python -m binjax.cli ARGS`` is ``binjax ARGS``."""

import sys

from ._main import main

sys.exit(main())
