"""`python -m jaxctrl ...`: the `jaxctrl` command."""

import sys

from .cli import main

sys.exit(main())
