"""``python -m jaxtiming.cli``: the ``jaxtiming`` command."""

import sys

from jaxtiming.cli import main

sys.exit(main())
