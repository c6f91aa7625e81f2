"""``python -m railspectrum``: the command line."""

import sys

from railspectrum.cli import main

sys.exit(main())
