"""A red cell carried through a 9.3 µm channel: frames, GIF, MP4, CSV and summary.json in
results/channel/. ``python scenes/channel.py --help`` lists every parameter with its unit."""

import sys

from tirbc.scenes.channel import main

if __name__ == "__main__":
    sys.exit(main())
