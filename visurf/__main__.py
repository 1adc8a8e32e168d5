"""``python -m visurf`` runs the command line."""

from visurf.cli import entry

entry()
