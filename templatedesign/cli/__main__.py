"""``python -m templatedesign.cli``."""

import sys

from . import main

sys.exit(main())
