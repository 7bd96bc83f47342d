"""`python -m learner` is `tether learn`: an entry point, which hands its arguments to the one
command line (tether/cli.py) that parses them. No module of the package imports tether/."""

import sys

from tether.cli import main

sys.exit(main(["learn", *sys.argv[1:]]))
