"""Red cells at a given haematocrit through a 2D channel: frames, GIF, MP4, CSV and summary.json in
results/suspension/. ``python scenes/suspension.py --help`` lists every parameter with its unit."""

import sys

from tirbc.scenes.suspension import main

if __name__ == "__main__":
    sys.exit(main())
