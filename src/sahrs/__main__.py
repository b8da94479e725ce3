import sys

from sahrs.cli.main import main

sys.exit(main())
