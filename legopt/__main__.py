import sys

from legopt.cli import main

sys.exit(main())
