"""``python -m parachute_sim.cli``: the ``parachute-sim`` command line."""

import sys

from parachute_sim.cli import main

sys.exit(main())
