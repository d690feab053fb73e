"""``python -m epsilon_gym``: the ``epsilon-gym`` console script."""

import sys

from .cli import main

sys.exit(main())
