"""``python -m synth``: the same command line as ``synth``."""

import sys

from .cli import main

if __name__ == "__main__":
    sys.exit(main())
