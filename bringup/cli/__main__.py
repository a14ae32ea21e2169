"""``python -m bringup.cli``: the ``petcat`` command without the console script."""

import sys

from bringup.cli import main

sys.exit(main())
