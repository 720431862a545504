"""``python -m jaxtiming.cli``: the ``jaxtiming`` command."""

import sys

from jaxtiming.cli import main

if __name__ == "__main__":
    sys.exit(main())
