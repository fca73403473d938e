"""A red cell bound to a capillary wall, torn off by a growing flow: frames, GIF, MP4, CSV and
summary.json in results/detachment/. ``python scenes/detachment.py --help`` lists every parameter
with its unit."""

import sys

from tirbc.scenes.detachment import main

if __name__ == "__main__":
    sys.exit(main())
