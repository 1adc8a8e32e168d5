"""``python -m visurf`` runs the command line."""

import sys

from visurf.cli import main

sys.exit(main())
