import sys

from binpick.cli import main

sys.exit(main())
