"""``python -m gfimu.cli``: the same as the ``gfimu`` command."""

import sys

from gfimu.cli import main

sys.exit(main())
