"""The longest function and the longest module of the package, against the limits we keep.

    python scripts/check_sizes.py [--package DIR] [--max-function 80] [--max-module 500]

A function's length is its span in lines, from its ``def`` (decorators excluded) to its last line,
docstring, comments and nested functions included; a module's is its line count. Prints the
longest of each and every one over its limit, and exits 1 when any is over (0 otherwise); the
last line is one JSON object.
"""

import argparse
import ast
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MAX_FUNCTION_LINES = 80
MAX_MODULE_LINES = 500


def function_lengths(path: Path) -> list[tuple[int, str]]:
    """(lines, "module:line name") of every function and method in the file at ``path``."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            found.append((node.end_lineno - node.lineno + 1, f"{path}:{node.lineno} {node.name}"))
    return found


def measure(package: Path) -> tuple[list, list]:
    """(functions, modules): (lines, where) of each, longest first."""
    functions, modules = [], []
    for path in sorted(package.rglob("*.py")):
        shown = path.relative_to(package.parent)
        modules.append((len(path.read_text(encoding="utf-8").splitlines()), str(shown)))
        functions += [
            (n, where.replace(str(path), str(shown), 1)) for n, where in function_lengths(path)
        ]
    return sorted(functions, reverse=True), sorted(modules, reverse=True)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--package", type=Path, default=ROOT / "tirbc", help="package folder")
    parser.add_argument("--max-function", type=int, default=MAX_FUNCTION_LINES, help="[lines]")
    parser.add_argument("--max-module", type=int, default=MAX_MODULE_LINES, help="[lines]")
    args = parser.parse_args(argv)
    if not args.package.is_dir():
        parser.error(f"--package={str(args.package)!r}: not a folder")
    functions, modules = measure(args.package)
    if not modules:
        parser.error(f"--package={str(args.package)!r}: no Python module in it")
    long_functions = [f for f in functions if f[0] > args.max_function]
    long_modules = [m for m in modules if m[0] > args.max_module]
    print(f"longest function: {functions[0][0]} lines, {functions[0][1]}" if functions else "")
    print(f"longest module: {modules[0][0]} lines, {modules[0][1]}")
    for n, where in long_functions:
        print(f"function over {args.max_function} lines: {n} lines, {where}")
    for n, where in long_modules:
        print(f"module over {args.max_module} lines: {n} lines, {where}")
    result = {
        "longest_function": {"lines": functions[0][0], "at": functions[0][1]}
        if functions
        else None,
        "longest_module": {"lines": modules[0][0], "at": modules[0][1]},
        "functions_over": len(long_functions),
        "modules_over": len(long_modules),
        "limits": {"function": args.max_function, "module": args.max_module},
    }
    print(json.dumps(result))
    return 1 if long_functions or long_modules else 0


if __name__ == "__main__":
    sys.exit(main())
