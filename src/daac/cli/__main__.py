"""``python -m daac.cli``: the ``daac`` command."""

import sys

from daac.cli import main

sys.exit(main())
