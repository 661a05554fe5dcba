"""``python -m teleop_design``: the ``teleop-design`` command."""

import sys

from .cli import main

sys.exit(main())
