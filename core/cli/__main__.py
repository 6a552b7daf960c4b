"""``python -m tipover.core.cli``: the engine's commands without the service."""

import sys

from tipover.core.cli.main import main

sys.exit(main())
