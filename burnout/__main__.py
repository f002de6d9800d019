"""`python -m burnout`: the `burnout` tool (signals are handled from main's first line)."""

import sys

from burnout.cli import main

sys.exit(main())
