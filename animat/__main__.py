"""``python -m animat``: the command line (:func:`animat.cli.main`)."""

import sys

from animat.cli import main

sys.exit(main())
