"""`python -m tether` is `tether`."""

import sys

from tether.cli import main

sys.exit(main())
