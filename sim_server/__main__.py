"""`python -m sim_server` is `tether sim`: an entry point, which hands its arguments to the one
command line (tether/cli.py) that parses them. No module of the package imports tether/."""

import sys

from tether.cli import main

sys.exit(main(["sim", *sys.argv[1:]]))
