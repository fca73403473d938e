"""Scene parameters: one table per scene, with units, defaults and limits; read from defaults, then a
TOML file (``--config``), then the command line, each overriding the one before.

A :class:`Param` names its unit and its limits, so ``--help`` lists every parameter with its unit
and a value beyond a limit is refused, naming the parameter, the value and the limit, before any
work starts (:class:`SceneInputError`, exit code 2).
"""

from __future__ import annotations

import argparse
import difflib
import math
import os
import sys
import tomllib
from dataclasses import dataclass
from pathlib import Path

from tirbc.units import CAPILLARY_NUMBER_DEFINITION


class SceneInputError(ValueError):
    """A parameter a scene cannot run with; the message names it, its value and the limit."""


MAX_THREADS = 4 * (os.cpu_count() or 1)
"""--threads above this is refused: more threads than four per core only cost."""


def _flag(name: str) -> str:
    return "--" + name.replace("_", "-")


@dataclass(frozen=True)
class Param:
    """One scene parameter.

    Attributes:
        name: identifier (``ks_membrane``); the flag is ``--ks-membrane``, the TOML key either form.
        default: value used when neither the TOML file nor the command line sets it; its type
            (float, int, str, bool) is the parameter's type. None: optional, no value.
        unit: unit shown in ``--help`` ("µm/s", "paper units", "-" for dimensionless).
        help: one line on what it does.
        low, high: limits; ``low_open`` / ``high_open`` make them strict (value > low).
        choices: allowed values of a str parameter.
        kind: the type when ``default`` is None.
        aliases: former names, still taken on the command line and in TOML files with a warning
            (once a run) that names the new one.
    """

    name: str
    default: object
    unit: str
    help: str
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    high_open: bool = False
    choices: tuple[str, ...] | None = None
    kind: type | None = None
    aliases: tuple[str, ...] = ()

    @property
    def flag(self) -> str:
        return _flag(self.name)

    @property
    def type(self) -> type:
        return self.kind if self.kind is not None else type(self.default)

    def convert(self, value):
        """``value`` as this parameter's type, or SceneInputError."""
        kind = self.type
        if value is None:
            return None
        if isinstance(value, bool) and kind is not bool:
            raise SceneInputError(
                f"{self.flag}={value!r}: must be a {kind.__name__} ({self.unit}), not a boolean"
            )
        if kind is str and not isinstance(value, str):
            raise SceneInputError(f"{self.flag}={value!r}: must be a string ({self.unit})")
        if kind is str and self.unit == "path" and not value.strip():
            raise SceneInputError(f"{self.flag}={value!r}: must be a non-empty path")
        try:
            if kind is bool:
                if isinstance(value, bool):
                    return value
                text = str(value).strip().lower()
                if text in ("1", "true", "yes", "on"):
                    return True
                if text in ("0", "false", "no", "off"):
                    return False
                raise ValueError
            if kind is int:
                if isinstance(value, float) and not value.is_integer():
                    raise ValueError
                return int(value)
            if kind is float:
                return float(value)
            return str(value)
        except (TypeError, ValueError):
            raise SceneInputError(
                f"{self.flag}={value!r}: must be a {kind.__name__} ({self.unit})"
            ) from None

    def check(self, value) -> None:
        """Raise SceneInputError when ``value`` is outside the limits or choices."""
        if value is None or isinstance(value, bool):
            return
        if self.choices is not None and value not in self.choices:
            raise SceneInputError(
                f"{self.flag}={value!r}: must be one of {', '.join(self.choices)}"
            )
        if isinstance(value, int | float):
            if not math.isfinite(value):
                raise SceneInputError(f"{self.flag}={value!r}: must be finite")
            unit = "" if self.unit in ("-", "") else f" {self.unit}"
            if self.low is not None:
                bad = value <= self.low if self.low_open else value < self.low
                if bad:
                    op = ">" if self.low_open else ">="
                    raise SceneInputError(f"{self.flag}={value!r}: must be {op} {self.low}{unit}")
            if self.high is not None:
                bad = value >= self.high if self.high_open else value > self.high
                if bad:
                    op = "<" if self.high_open else "<="
                    raise SceneInputError(f"{self.flag}={value!r}: must be {op} {self.high}{unit}")


def positive(name, default, unit, help, **kw) -> Param:
    return Param(name, default, unit, help, low=0.0, low_open=True, **kw)


COMMON = (
    Param("arch", "cpu", "-", "Taichi backend", choices=("cpu", "cuda", "vulkan", "auto")),
    Param("precision", "f64", "-", "floating-point precision of all fields", choices=("f32", "f64")),
    Param("threads", None, "-", "CPU threads (default: all cores)", low=1, high=MAX_THREADS, kind=int),
    Param("out", None, "path", "output folder (default: results/<scene>)", kind=str),
    Param("frames", 60, "-", "frames to render over the expected run (0: none)", low=0),
    Param("every", None, "steps", "steps between frames (overrides --frames)", low=1, kind=int),
    Param("sample_every", None, "steps", "steps between rows of the CSV (default: scene's)", low=1, kind=int),
    Param("max_steps", None, "steps", "stop after this many steps even if not settled", low=1, kind=int),
    Param("settle", True, "-", "stop when the observable has settled (false: run to --max-steps)"),
    Param("field", "speed", "-", "flow field drawn behind the cell", choices=("speed", "vorticity")),
    positive("color_max", None, "µm/s or 1/s", "top of the colour scale of --field (default: each frame's own range)", kind=float),
    Param("hold", True, "-", "keep the --gui window open on the last frame until it is closed"),
    Param("image_width", 800, "px", "width of the frames", low=160, high=4096),
    Param("fps", 15, "1/s", "frame rate of the GIF and MP4", low=1, high=120),
    Param("vtk", False, "-", "also write VTK files (fluid and cells): at each frame, or every --vtk-every steps"),
    Param("vtk_every", None, "steps", "steps between VTK files (default: one with each frame; with --vtk)", low=1, kind=int),
    Param("gui", False, "-", "show the frames in a live window (needs a display)"),
    Param("quiet", False, "-", "no progress bar"),
    Param("checkpoint_every", None, "steps", "steps between checkpoints (default: one every 5 minutes of wall time; always one at the end)", low=1, kind=int),
    Param("resume", None, "path", "continue the run saved in this checkpoint (its parameters must match)", kind=str),
    positive("resolution", 12.0, "nodes per cell diameter", "lattice resolution: nodes across the 7.82 µm cell", high=200.0),
    Param("tau", 1.0, "-", "BGK relaxation time", low=0.5, low_open=True, high=5.0),
    positive("reynolds", 0.2, "-", "model Reynolds number U D / nu of the similarity-scaled lattice (D: cell diameter)", high=10.0),
    positive("ks_membrane", 1.58e6, "paper units", "membrane link stiffness Ks (the seed's 'N'; paper models only, see --membrane-modulus)"),
    Param("av_membrane", 52.6, "paper units", "membrane link damping Av (the seed's 'N s')", low=0.0),
    positive("ks_cytosol", 2.38e5, "paper units", "cytosol link stiffness Ks"),
    Param("av_cytosol", 11.3, "paper units", "cytosol link damping Av", low=0.0),
    Param("model", "membrane", "-", "cell model: red-cell (a red cell in physical units: the membrane ring with a strain-hardening law, bending and an area penalty, fitted on capillary data), membrane (the seed's linear ring with bending and an area penalty, at its former fitted scale), network (the seed's 20 + 3 network at the seed's force scale with bending and the area penalty) or seed (the paper's pure network)", choices=("red-cell", "membrane", "network", "seed")),
    positive("force_scale", None, "N per paper unit", "newtons per paper force unit of --ks-* and --av-* (default: the model's; membrane 2.88e-18; network and seed 1.83e-16, the seed's scale; not with --model red-cell, whose constants are physical)", kind=float),
    positive("membrane_modulus", None, "N/m", "red-cell: the membrane ring's tension per unit strain per unit depth, Ks / d_p (default: the fitted value, docs/cell_model.md)", kind=float),
    Param("membrane_viscosity", None, "N s/m", "red-cell: the membrane's surface viscosity, Av / d_p (default: the fitted value)", low=0.0, kind=float),
    Param("bending_modulus", None, "J", "membrane bending modulus (default: the model's; red-cell, membrane and network 1.8e-19, seed 0)", low=0.0, kind=float),
    Param("area_modulus", None, "Pa", "modulus of the enclosed-area penalty (default: the model's; red-cell, membrane and network 1000, seed 0)", low=0.0, kind=float),
    Param("cytosol", None, "-", "the seed's 3 cytosol particles and their links (default: the model's; red-cell and membrane no, network and seed yes; not with --model red-cell)", kind=bool),
    Param("ring_law", None, "-", "tension law of the membrane ring links (default: the model's; red-cell fene, the others linear): linear (seed eq. 15), evans (seed eq. 8) or fene (stiffens towards --max-strain)", choices=("linear", "evans", "fene"), kind=str),
    positive("fene_max_strain", None, "-", "largest strain of a fene ring link (default: the model's; 1.0 for a model whose law is not fene)", high=2.0, kind=float),
    Param("coupling", "momentum_exchange", "-", "fluid force on the cell", choices=("momentum_exchange", "drag")),
    Param("refill", "extrapolation", "-", "how nodes the membrane uncovers are filled", choices=("extrapolation", "equilibrium")),
    Param("integrator", "overdamped", "-", "time integration of the cell's particles", choices=("overdamped", "inertial")),
    positive("cell_mass_pg", 27.2, "pg", "mass of the cell, shared evenly by its particles (--integrator inertial only; kept as given in the similarity-scaled model, whose forces are 1/s of the physical ones, so the model's inertia is s times the real cell's)"),
    Param("cell_substeps", None, "-", "cell steps per lattice step (the cell's dt is the lattice's over this; default: the fewest the cell's stability limit allows)", low=1, high=64, kind=int),
    Param("streaming", "auto", "-", "the lattice's streaming: pull (two population arrays), aa (one array, in place: faster on large lattices, slower to compile; the same flow to round-off) or auto (aa from 256^2 nodes on)", choices=("auto", "pull", "aa")),
)  # fmt: skip
"""Parameters every scene takes."""

PRESSURE_PUSH = Param("pressure_push", True, "-", "push the cells with the drive's pressure gradient on the fluid they enclose (G A d per cell; false: the body force on the lattice's fluid only, as the seed)")  # fmt: skip
"""The scenes driven by a pressure gradient take this."""

COMMON_NAMES = frozenset(p.name for p in COMMON)

RUN_CONTROLS = frozenset(
    ("arch", "threads", "out", "frames", "every", "sample_every", "max_steps", "settle", "field")
    + ("image_width", "fps", "vtk", "gui", "quiet", "checkpoint_every", "resume", "color_max")
    + ("hold", "vtk_every")
)
"""The common parameters that do not change what a run computes (backend, output, cadence of
frames and rows, the step limit): a checkpointed run may continue with others."""


_warned_aliases: set[str] = set()


def warn_alias(old: str, new: str) -> None:
    """Say once a process that ``old`` is a former name of ``new`` (on stderr)."""
    if old not in _warned_aliases:
        _warned_aliases.add(old)
        print(f"warning: {old} is a former name of {new}; use {new}", file=sys.stderr)


class _AliasAction(argparse.Action):
    """Stores a former flag's value under the parameter's name, warning once."""

    def __init__(self, *args, new_flag: str, **kw):
        self.new_flag = new_flag
        super().__init__(*args, **kw)

    def __call__(self, parser, namespace, values, option_string=None):
        warn_alias(option_string, self.new_flag)
        setattr(namespace, self.dest, values)


def with_defaults(params: tuple[Param, ...], **defaults) -> tuple[Param, ...]:
    """``params`` with some defaults replaced (a scene's own choice of a common parameter)."""
    from dataclasses import replace

    unknown = set(defaults) - {p.name for p in params}
    if unknown:
        raise KeyError(f"unknown parameters {sorted(unknown)}")
    return tuple(replace(p, default=defaults[p.name]) if p.name in defaults else p for p in params)


class _Parser(argparse.ArgumentParser):
    """Exact flag names only (no prefixes), and every error in one line naming the flag, with a
    "did you mean" for a near miss; exits 2 like argparse."""

    def error(self, message: str):
        flags = [f for a in self._actions for f in a.option_strings if f.startswith("--")]
        if message.startswith("unrecognized arguments:"):
            given = [w for w in message.split(":", 1)[1].split() if w.startswith("-")]
            hints = []
            for word in given:
                stem = word.split("=")[0]
                near = [f for f in flags if f.startswith(stem)]  # a prefix is not taken
                near = near or difflib.get_close_matches(stem, flags, n=1, cutoff=0.6)
                hints.append(f"{word} (did you mean {' or '.join(near[:3])}?)" if near else word)
            if hints:
                message = "unknown option " + ", ".join(hints) + "; see --help"
        print(f"{self.prog}: error: {message}", file=sys.stderr)
        raise SystemExit(2)


def build_parser(prog: str, description: str, params: tuple[Param, ...]) -> argparse.ArgumentParser:
    parser = _Parser(
        prog=prog,
        description=description,
        epilog=f"capillary_number, where config.json reports it: {CAPILLARY_NUMBER_DEFINITION}.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        allow_abbrev=False,
    )
    parser.add_argument(
        "--config", metavar="FILE.toml", help="TOML file of parameter values (names as below)"
    )
    for p in params:
        unit = "" if p.unit in ("-", "") else f" [{p.unit}]"
        default = "" if p.default is None else f" (default: {p.default})"
        choices = f" {{{','.join(p.choices)}}}" if p.choices else ""
        if p.type is bool:
            parser.add_argument(
                p.flag,
                dest=p.name,
                action=argparse.BooleanOptionalAction,
                default=None,
                help=f"{p.help}{default}",
            )
        else:
            parser.add_argument(
                p.flag,
                dest=p.name,
                default=None,
                metavar=p.type.__name__.upper(),
                help=f"{p.help}{unit}{choices}{default}",
            )
        for old in p.aliases:
            parser.add_argument(
                _flag(old),
                dest=p.name,
                default=None,
                action=_AliasAction,
                new_flag=p.flag,
                help=argparse.SUPPRESS,
            )
    return parser


def resolve(params: tuple[Param, ...], args: argparse.Namespace, spec=None):
    """The run's :class:`~tirbc.scenes.spec.Spec` (of class ``spec``, by default one made from
    ``params``): defaults, then ``args.config`` (TOML), then the command line; each converted and
    checked.

    Raises:
        SceneInputError: an unreadable or unknown TOML entry, a value of the wrong type or beyond a
            limit.
    """
    values = {p.name: p.default for p in params}
    by_name = {p.name: p for p in params}
    former = {old: p for p in params for old in p.aliases}
    if args.config:
        path = Path(args.config)
        try:
            table = tomllib.loads(path.read_text(encoding="utf-8"))
        except UnicodeDecodeError as err:
            raise SceneInputError(
                f"--config={str(path)!r}: not UTF-8 text (byte {err.start}); TOML files are UTF-8"
            ) from None
        except OSError as err:
            raise SceneInputError(
                f"--config={str(path)!r}: cannot read: {err.strerror or err}"
            ) from None
        except tomllib.TOMLDecodeError as err:
            raise SceneInputError(f"--config={str(path)!r}: not valid TOML: {err}") from None
        for key, value in table.items():
            name = key.replace("-", "_")
            if name in former:
                warn_alias(f"{key!r} in --config", repr(former[name].name.replace("_", "-")))
                name = former[name].name
            if name not in by_name:
                raise SceneInputError(
                    f"--config={str(path)!r}: unknown parameter {key!r} (see --help)"
                )
            values[name] = by_name[name].convert(value)
    for p in params:
        given = getattr(args, p.name, None)
        if given is not None:
            values[p.name] = p.convert(given)
    from tirbc.scenes.spec import spec_type  # the spec checks each value against its limits

    return (spec or spec_type("Scene", params))(**values)
