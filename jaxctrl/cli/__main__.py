"""`python -m jaxctrl.cli ...`: the `jaxctrl` command."""

import sys

from . import main

sys.exit(main())
