"""``python -m tensfem``: the command line (see ``tensfem --help``)."""

import sys

from .cli import main

sys.exit(main())
