"""``python -m fvsolver``."""

import sys

from .cli import main

sys.exit(main())
