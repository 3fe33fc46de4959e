"""`python -m parajax._cli ...`: the same as the `parajax` command."""

import sys

from .main import main

sys.exit(main())
