"""``python -m vrmltools``."""

import sys

from vrmltools.entry import main

sys.exit(main())
