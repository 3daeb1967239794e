"""``python -m lqgltr`` runs the command line (:func:`lqgltr.cli.main`)."""

import sys

from .cli import main

sys.exit(main())
