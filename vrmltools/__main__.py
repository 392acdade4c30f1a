"""``python -m vrmltools``."""

import sys

from vrmltools.cli import main

sys.exit(main())
