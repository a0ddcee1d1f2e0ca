"""``python -m deepqsq``."""

import sys

from deepqsq.cli import main

sys.exit(main())
