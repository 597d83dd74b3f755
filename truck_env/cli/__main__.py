"""``python -m truck_env.cli``: the ``truck-env`` command."""

import sys

from truck_env.cli import main

sys.exit(main())
