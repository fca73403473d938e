"""A red cell through a narrowed channel: frames, GIF, MP4, CSV and summary.json in
results/stenosis/. ``python scenes/stenosis.py --help`` lists every parameter with its unit."""

import sys

from tirbc.scenes.runner import main
from tirbc.scenes.stenosis import Stenosis

if __name__ == "__main__":
    sys.exit(main(Stenosis))
