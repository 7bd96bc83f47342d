"""`python -m learner` is `tether learn`."""

import sys

from tether.cli import main

sys.exit(main(["learn", *sys.argv[1:]]))
