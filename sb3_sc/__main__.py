import sys

from sb3_sc.cli import main

sys.exit(main())
