"""The demo's command line: ``python -m rotor_monitor.demo`` (what ``scripts/demo`` runs)."""

import sys

from rotor_monitor.demo.run import main

sys.exit(main())
