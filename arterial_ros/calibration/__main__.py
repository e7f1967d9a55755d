"""``python -m arterial_ros.calibration``: the ``calibrate_signals`` command (docs/SIGNALS.md)."""
import sys

from arterial_ros.calibration.cli import main

sys.exit(main())
