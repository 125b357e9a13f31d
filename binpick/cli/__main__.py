"""`python -m binpick`: the command line."""

import sys

from binpick.cli import main

sys.exit(main())
