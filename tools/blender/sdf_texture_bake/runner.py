"""Finds and runs the `sdf-bake` binary: preset list, command line, a polled subprocess."""

import math
import os
import shutil
import subprocess
import time


class BakeError(Exception):
    """One line for the user (shown with `Operator.report`)."""


def find_binary(configured):
    """The binary set in the preferences, else `sdf-bake` on PATH."""
    if configured:
        path = os.path.abspath(os.path.expanduser(configured))
        if not os.path.isfile(path):
            raise BakeError(f"sdf-bake not found at {path} (set in the add-on's preferences)")
        if not os.access(path, os.X_OK):
            raise BakeError(f"{path} is not executable (set in the add-on's preferences)")
        return path
    found = shutil.which("sdf-bake")
    if not found:
        raise BakeError(
            "sdf-bake not found on PATH: install it (cargo install --path crates/sdf-bake) "
            "or set its path in the add-on's preferences"
        )
    return found


_preset_cache = {}


def list_presets(binary):
    """(name, description) of every built-in preset, from `sdf-bake --list-presets`; cached
    per binary and modification time, because Blender asks on every redraw."""
    key = (binary, os.path.getmtime(binary))
    if key not in _preset_cache:
        r = subprocess.run(
            [binary, "--list-presets"], capture_output=True, text=True, timeout=30
        )
        if r.returncode != 0:
            raise BakeError(last_line(r.stderr) or f"{binary} --list-presets failed")
        presets = []
        for line in r.stdout.splitlines():
            parts = line.strip().split(None, 1)
            if parts:
                presets.append((parts[0], parts[1].strip() if len(parts) > 1 else ""))
        if not presets:
            raise BakeError(f"{binary} --list-presets printed no preset")
        _preset_cache[key] = presets
    return _preset_cache[key]


def last_line(text):
    """The last non-empty line: sdf-bake reports an error in one line, after any warnings."""
    lines = [l.strip() for l in text.splitlines() if l.strip()]
    return lines[-1] if lines else ""


def command(binary, model, output, settings):
    """The sdf-bake command line. `settings` is a dict: preset, seed, size, samples, uv
    (auto/keep/generate), maps (list), points or spacing (or neither)."""
    cmd = [
        binary, model,
        "--preset", settings["preset"],
        "--seed", str(settings["seed"]),
        "--size", str(settings["size"]),
        "--samples", str(settings["samples"]),
        "--uv", settings["uv"],
        "--maps", ",".join(settings["maps"]),
        "-o", output,
        "--json",
    ]
    if settings.get("points"):
        cmd += ["--points", str(settings["points"])]
    elif settings.get("spacing"):
        cmd += ["--spacing", repr(float(settings["spacing"]))]
    # No --allow-outside-paths: a preset file (say, a download) may still only name images
    # in its own folder, as on the command line.
    return cmd


def expected_seconds(settings, triangles):
    """A rough duration, only to pace the progress bar (sdf-bake reports no progress when
    its stderr is not a terminal): texels times samples, plus the mesh."""
    texels = settings["size"] ** 2 * max(1, settings["samples"])
    return 1.0 + texels / 2.5e6 + triangles / 4e5


class Job:
    """A running sdf-bake: started in a temporary folder, polled without blocking, so a
    modal operator keeps Blender responsive and can cancel."""

    def __init__(self, cmd, workdir, expected):
        self.workdir = workdir
        self.expected = max(expected, 0.5)
        self.started = time.monotonic()
        self._out = open(os.path.join(workdir, "stdout.txt"), "wb")
        self._err = open(os.path.join(workdir, "stderr.txt"), "wb")
        try:
            # Files, not pipes: the output can never fill a pipe while nobody reads it.
            self.proc = subprocess.Popen(
                cmd, stdout=self._out, stderr=self._err, stdin=subprocess.DEVNULL,
                cwd=workdir,
            )
        except OSError as e:
            self._close()
            raise BakeError(f"could not run {cmd[0]}: {e.strerror or e}") from None

    def fraction(self):
        """0..1, approaching 1 as the elapsed time passes the expected one."""
        t = time.monotonic() - self.started
        return 1.0 - math.exp(-t / self.expected)

    def poll(self):
        """None while running, else the exit status."""
        return self.proc.poll()

    def cancel(self):
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()
        self._close()

    def result(self):
        """(stdout, stderr) of the finished process; raises BakeError on failure."""
        code = self.proc.wait()
        self._close()
        with open(os.path.join(self.workdir, "stdout.txt"), encoding="utf-8", errors="replace") as f:
            out = f.read()
        with open(os.path.join(self.workdir, "stderr.txt"), encoding="utf-8", errors="replace") as f:
            err = f.read()
        if code != 0:
            raise BakeError(last_line(err) or f"sdf-bake exited with status {code}")
        return out, err

    def _close(self):
        for f in (self._out, self._err):
            if not f.closed:
                f.close()
