import sys

from ccpp_cosim.cli import main

sys.exit(main())
