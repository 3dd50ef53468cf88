"""``python -m dwenv ...``: the ``dwenv`` command, for where its script is not on PATH."""

import sys

from dwenv.cli import main

sys.exit(main())
