import sys

from gmrt_analysis.cli import main

if __name__ == '__main__':
    sys.exit(main())
