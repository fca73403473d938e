"""Continuing a run: the command line that repeats it, the one that resumes it from a checkpoint,
and the check that a checkpoint belongs to the scene and parameters of the run that loads it."""

import shlex
import sys
from pathlib import Path

from tirbc import checkpoint
from tirbc.scenes.params import SceneInputError


def command_line(name: str, argv) -> list[str]:
    """The command line of this run, as a user would type it again: the script as it was
    started (``scenes/<name>.py`` when the scene runs from elsewhere, a test or a sweep)."""
    script = sys.argv[0] if Path(sys.argv[0]).name == f"{name}.py" else f"scenes/{name}.py"
    return ["python", script, *[str(a) for a in argv]]


def resume_command(command: list[str], checkpoint_path: Path) -> str:
    """The command that continues this run from ``checkpoint_path``: the same parameters, with
    --resume in place of any earlier one."""
    kept, skip = [], False
    for word in command:
        if skip:
            skip = False
            continue
        if word == "--resume":
            skip = True
            continue
        if word.startswith("--resume="):
            continue
        kept.append(word)
    return shlex.join([*kept, "--resume", str(checkpoint_path)])


def read_resume(values, scene_cls) -> dict:
    """The ``extra`` of the checkpoint named by --resume, refused (SceneInputError) when it cannot
    be read, was written by another scene or with other physical parameters."""
    path = values["resume"]
    try:
        extra = checkpoint.extra_of(checkpoint.read(path))
    except ValueError as err:
        raise SceneInputError(f"--resume={path!r}: {err}") from None
    keys = ("values", "scene", "rows", "frames", "last_frame_step", "vtk_files")
    if (
        not isinstance(extra, dict)
        or not set(keys) <= set(extra)
        or not isinstance(extra["values"], dict)
        or not isinstance(extra["scene"], dict)
        or not isinstance(extra["rows"], list)
    ):
        raise SceneInputError(f"--resume={path!r}: not a checkpoint of a scene run")
    saved = dict(extra["values"])
    for p in scene_cls.PARAMS:  # a checkpoint saved under a parameter's former name
        for old in p.aliases:
            if old in saved and p.name not in saved:
                saved[p.name] = saved.pop(old)
    writer = extra.get("scene_name")
    if writer is None:  # a checkpoint from before the scene's name was saved in it
        foreign = set(saved) - {p.name for p in scene_cls.PARAMS}
        writer = "another scene" if foreign else scene_cls.NAME
    if writer != scene_cls.NAME:
        name = f"scenes/{writer}.py" if writer != "another scene" else writer
        raise SceneInputError(
            f"--resume={path!r}: a checkpoint of {name}, not of scenes/{scene_cls.NAME}.py; "
            "resume it with the scene that wrote it"
        )
    for name, value in values.physics().items():
        if saved.get(name) != value:
            flag = "--" + name.replace("_", "-")
            raise SceneInputError(
                f"--resume={path!r}: {flag}={value!r} differs from the checkpoint's "
                f"{saved.get(name)!r}; a run continues only with its own parameters"
            )
    return extra
