"""The install lock (``requirements.lock`` beside ``pyproject.toml``) and how the running environment compares to
it: the lock's identity (sha256 of the file), the packages installed at another version than locked, the locked
ones missing, and the installed ones the lock does not hold. ``glovebox --version`` prints it; ``setup.sh`` uses
``python -m nodes.cli.install_lock --not-locked`` to remove what a fresh install would not have.

Names compare as PEP 503 normalises them (lower case, runs of ``-``, ``_``, ``.`` as one ``-``).
"""

from __future__ import annotations

import hashlib
import re
import sys
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path

PROJECT = "glovebox"
_PIN = re.compile(r"^([A-Za-z0-9][A-Za-z0-9._-]*)==([^\s;\\]+)")


def normalise(name: str) -> str:
    """A distribution name as PEP 503 compares it."""
    return re.sub(r"[-_.]+", "-", name).lower()


def lock_path() -> Path:
    """``requirements.lock`` of the checkout this package runs from."""
    return Path(__file__).resolve().parents[2] / "requirements.lock"


def read_lock(path: Path) -> dict[str, str]:
    """Normalised name → pinned version of every ``name==version`` line of the lock."""
    pins = {}
    for line in path.read_text().splitlines():
        m = _PIN.match(line)
        if m:
            pins[normalise(m.group(1))] = m.group(2)
    return pins


def installed() -> dict[str, str]:
    """Normalised name → version of every distribution in this environment."""
    return {normalise(d.metadata["Name"]): d.version for d in metadata.distributions() if d.metadata["Name"]}


@dataclass
class LockComparison:
    """How the environment differs from the lock: ``changed`` (name, installed, locked), ``missing`` locked names
    not installed, ``not_locked`` installed names the lock does not hold (the project itself excepted)."""

    digest: str
    packages: int
    changed: list[tuple[str, str, str]] = field(default_factory=list)
    missing: list[str] = field(default_factory=list)
    not_locked: list[str] = field(default_factory=list)

    @property
    def matches(self) -> bool:
        return not (self.changed or self.missing or self.not_locked)

    def summary(self) -> str:
        if self.matches:
            return f"installed packages equal the lock ({self.packages})"
        parts = [f"{n} {have} (lock {want})" for n, have, want in self.changed]
        parts += [f"{n} missing" for n in self.missing] + [f"{n} not in the lock" for n in self.not_locked]
        return f"installed packages DIFFER from the lock: {', '.join(parts)}"


def compare(path: Path, present: dict[str, str] | None = None) -> LockComparison:
    """Compare the environment (``present``, default: this one) with the lock at ``path``."""
    pins = read_lock(path)
    present = installed() if present is None else present
    out = LockComparison(digest=hashlib.sha256(path.read_bytes()).hexdigest(), packages=len(pins))
    for name, want in sorted(pins.items()):
        have = present.get(name)
        if have is None:
            out.missing.append(name)
        elif have != want:
            out.changed.append((name, have, want))
    out.not_locked = sorted(n for n in present if n not in pins and n != PROJECT)
    return out


def version_text() -> str:
    """What ``glovebox --version`` prints: the project's version, the lock's identity, how the environment
    compares, and the versions results depend on (the physics engine's above all)."""
    try:
        own = metadata.version(PROJECT)
    except metadata.PackageNotFoundError:
        own = "(not installed)"
    lines = [f"glovebox {own}"]
    path = lock_path()
    if path.is_file():
        c = compare(path)
        lines.append(f"lock {path.name} sha256:{c.digest[:12]}, {c.summary()}")
    else:
        lines.append("lock: none beside this installation (requirements.lock is in the source checkout)")
    engines = ("mujoco", "numpy", "eclipse-zenoh", "open3d-cpu", "pin", "ompl", "msgspec", "mcap")
    have = installed()
    lines.append("engines: " + ", ".join(f"{n} {have.get(n, 'missing')}" for n in engines))
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """``--not-locked``: print the installed distributions the lock does not hold, one a line."""
    args = sys.argv[1:] if argv is None else argv
    if args != ["--not-locked"]:
        print("usage: python -m nodes.cli.install_lock --not-locked", file=sys.stderr)
        return 2
    for name in compare(lock_path()).not_locked:
        print(name)
    return 0


if __name__ == "__main__":
    sys.exit(main())
