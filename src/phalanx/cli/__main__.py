"""``python -m phalanx.cli``: the same as the ``phalanx`` command."""

import sys

from . import main

sys.exit(main())
