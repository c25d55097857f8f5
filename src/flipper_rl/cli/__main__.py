"""``python -m flipper_rl.cli``: the ``flipper-rl`` command."""

import sys

from flipper_rl.cli.app import main

sys.exit(main())
