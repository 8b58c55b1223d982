"""``python -m taichi_seg`` is the ``taichi-seg`` command."""

import sys

from .cli import main

sys.exit(main())
