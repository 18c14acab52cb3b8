"""`python -m smc_pin` runs the `smc-pin` command."""

import sys

from smc_pin.cli import main

sys.exit(main())
