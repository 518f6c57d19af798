"""``python -m reliefkit.cli``: the ``relief`` command, through the same entry as the console script."""

import sys

from ._entry import main

sys.exit(main())
