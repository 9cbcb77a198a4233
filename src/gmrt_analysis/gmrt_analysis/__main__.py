import sys

from gmrt_analysis.cli import main

sys.exit(main())
