"""``python -m tirbc.scenes``: the scenes there are, each with its script, what it reports and
its default run."""

import importlib
import sys

from tirbc.batch import SCENES


def main() -> int:
    for name in SCENES:
        module = importlib.import_module(f"tirbc.scenes.{name}")
        scene = next(v for v in vars(module).values() if getattr(v, "NAME", None) == name)
        summary = " ".join((scene.__doc__ or "").split())
        print(f"{name:<11} python scenes/{name}.py   reports {', '.join(scene.OBSERVABLES)}")
        print(f"{'':<11} {summary}")
    print("Each takes --help for its parameters.")
    return 0


if __name__ == "__main__":
    sys.exit(main())
