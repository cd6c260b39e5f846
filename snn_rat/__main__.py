"""``python -m snn_rat`` is the ``snn-rat`` command."""

import sys

from .cli import main

sys.exit(main())
