"""A red cell driven at 1000 µm/s onto a wall: frames, GIF, MP4, CSV and summary.json in
results/impact/. ``python scenes/impact.py --help`` lists every parameter with its unit."""

import sys

from tirbc.scenes.impact import main

if __name__ == "__main__":
    sys.exit(main())
