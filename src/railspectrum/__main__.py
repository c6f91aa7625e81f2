"""``python -m railspectrum``: the command line (:func:`railspectrum.cli.main`)."""

import sys

from railspectrum.cli import main

sys.exit(main())
