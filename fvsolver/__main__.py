"""``python -m fvsolver``."""

import sys

from fvsolver.front.cli import main

sys.exit(main())
