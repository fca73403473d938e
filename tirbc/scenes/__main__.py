"""``python -m tirbc.scenes``: the scenes there are, each with its script, what it reports and
its default run."""

import sys

from tirbc.scenes.registry import names, scene_class


def main() -> int:
    for name in names():
        scene = scene_class(name)
        summary = " ".join((scene.__doc__ or "").split())
        print(f"{name:<11} python scenes/{name}.py   reports {', '.join(scene.OBSERVABLES)}")
        print(f"{'':<11} {summary}")
    print("Each takes --help for its parameters.")
    return 0


if __name__ == "__main__":
    sys.exit(main())
