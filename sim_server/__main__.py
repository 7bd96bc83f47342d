"""`python -m sim_server` is `tether sim`."""

import sys

from tether.cli import main

sys.exit(main(["sim", *sys.argv[1:]]))
