import sys

from gmrt_common.startup import quiet_interrupt

quiet_interrupt('gmrt')   # Ctrl-C while the command loads: one line, no traceback

from gmrt_analysis.cli import main  # noqa: E402

if __name__ == '__main__':
    sys.exit(main())
