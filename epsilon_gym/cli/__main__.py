"""``python -m epsilon_gym.cli``: the ``epsilon-gym`` console script."""

import sys

from . import main

sys.exit(main())
