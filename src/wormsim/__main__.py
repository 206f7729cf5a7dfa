"""``python -m wormsim`` runs the command-line interface."""

import sys

from wormsim.cli import main

sys.exit(main())
