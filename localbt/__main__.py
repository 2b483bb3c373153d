import sys

from localbt.cli import main

sys.exit(main())
