import sys

from tbem.cli import main

sys.exit(main())
