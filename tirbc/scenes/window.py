"""The live window of a run (``--gui``): Taichi's GUI showing the frames as they are drawn, with
its own widgets as the controls; and the check that a display is there to open it on."""

import os
import socket
import sys
import time

import numpy as np


def display_problem() -> str | None:
    """Why Taichi's window cannot open here, or None when it can: on Linux the window is an X11
    one, so DISPLAY must name an X server that accepts a connection (a set variable is not
    enough)."""
    if sys.platform in ("darwin", "win32"):
        return None
    display = os.environ.get("DISPLAY", "")
    if not display:
        if os.environ.get("WAYLAND_DISPLAY"):
            return "WAYLAND_DISPLAY is set but DISPLAY is not; Taichi's window needs an X server"
        return "no display (DISPLAY is not set)"
    host, _, rest = display.rpartition(":")
    number = rest.split(".")[0]
    if not number.isdigit():
        return f"DISPLAY={display!r} is not of the form [host]:N"
    try:
        if host in ("", "unix"):
            path = f"/tmp/.X11-unix/X{number}"
            with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as sock:
                sock.settimeout(DISPLAY_TIMEOUT_S)
                try:
                    sock.connect(path)
                except OSError:
                    sock.connect("\0" + path)  # Linux's abstract socket, used by some servers
        else:
            with socket.create_connection((host, 6000 + int(number)), DISPLAY_TIMEOUT_S):
                pass
    except OSError as err:
        return f"DISPLAY={display!r}: no X server answers ({err.strerror or err})"
    return None


DISPLAY_TIMEOUT_S = 2.0
"""How long the display check waits for the X server to accept a connection."""


class LiveWindow:
    """The live window: Taichi's GUI showing the rendered frames, with Taichi's own widgets as
    controls (:mod:`tirbc.scenes.controls`): sliders for the drive and the cells' stiffness,
    buttons to pause and run, to step to the next frame, and to switch the field shown."""

    PANEL_WIDTH = 200
    PANEL_HEIGHT = 220
    """The widgets' panel [pixels]: room for two sliders and three buttons."""
    DRIVE_RANGE = (0.0, 3.0)
    STIFFNESS_RANGE = (0.25, 4.0)
    SLIDER_STEP = 0.05

    def __init__(self, title: str, size_hw):
        import taichi as ti

        h, w = size_hw
        # the frame on the left, Taichi's widgets (which it stacks at the top right) in a panel
        # of their own beside it
        self.frame_hw = (h, w)
        self.size_hw = (max(h, self.PANEL_HEIGHT), w + self.PANEL_WIDTH)
        self.gui = ti.GUI(title, res=(self.size_hw[1], self.size_hw[0]))
        self.control = None
        self.sliders = {
            "drive_scale": self.gui.slider("drive x", *self.DRIVE_RANGE, step=self.SLIDER_STEP),
            "stiffness_scale": self.gui.slider(
                "stiffness x", *self.STIFFNESS_RANGE, step=self.SLIDER_STEP
            ),
        }
        for slider in self.sliders.values():
            slider.value = 1.0
        self.shown = {name: 1.0 for name in self.sliders}
        self.pause_button = self.gui.button("pause / run")
        self.step_button = self.gui.button("step")
        self.field_button = self.gui.button("speed / vorticity")

    def attach(self, control) -> None:
        """The run's :class:`~tirbc.scenes.controls.LiveControl`; the sliders start at the
        values in force (those of a resumed run's checkpoint, say)."""
        self.control = control
        for name, value in control.values().items():
            self.sliders[name].value = value
            self.shown[name] = round(float(value), 4)

    def poll(self, step: int) -> list:
        """The changes asked for since the last poll: buttons pressed, sliders moved."""
        import taichi as ti

        from tirbc.scenes.controls import FIELDS, Change

        changes = []
        for event in self.gui.get_events(ti.GUI.PRESS):
            if event.key == self.pause_button:
                changes.append(Change("pause", not self.control.paused))
            elif event.key == self.step_button:
                changes.append(Change("step", True))
            elif event.key == self.field_button:
                other = FIELDS[(FIELDS.index(self.control.field) + 1) % len(FIELDS)]
                changes.append(Change("field", other))
        for name, slider in self.sliders.items():
            value = round(float(slider.value), 4)
            if value != self.shown[name]:
                self.shown[name] = value
                changes.append(Change(name, value))
        return changes

    def refused(self, change) -> None:
        """Put a slider back to the value in force after its change was refused."""
        if change.name in self.sliders:
            value = self.control.values()[change.name]
            self.sliders[change.name].value = value
            self.shown[change.name] = round(float(value), 4)

    def show(self, image: np.ndarray) -> bool:
        canvas = np.full(self.size_hw + (3,), 242, dtype=np.uint8)
        h, w = self.frame_hw
        canvas[:h, :w] = image
        self._image = np.ascontiguousarray(np.flipud(canvas).transpose(1, 0, 2)) / 255.0
        self.gui.set_image(self._image)
        self.gui.show()
        return self.gui.running

    def hold(self) -> None:
        """Keep showing the last frame until the window is closed (or Esc)."""
        import taichi as ti

        if getattr(self, "_image", None) is None:
            return

        while self.gui.running:
            if self.gui.get_event(ti.GUI.ESCAPE):
                break
            self.gui.set_image(self._image)
            self.gui.show()
            time.sleep(0.05)
