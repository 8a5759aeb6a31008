import sys

from condyle.cli import main

sys.exit(main())
