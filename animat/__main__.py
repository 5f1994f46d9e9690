import sys

from animat.cli import main

sys.exit(main())
