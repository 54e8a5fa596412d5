import sys

from shearjam.cli import main

sys.exit(main())
