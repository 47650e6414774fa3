"""The install lock: ``requirements.lock`` read and compared with an environment, and this test environment (what
``setup.sh`` installed) equal to it, as ``glovebox --version`` reports."""

from __future__ import annotations

import hashlib
import subprocess
import sys

from nodes.cli.install_lock import compare, lock_path, normalise, read_lock

LOCK = """\
# header
mujoco==4.2.0 \\
    --hash=sha256:00
Typing_Extensions==4.15.0 \\
    --hash=sha256:11
    # via pydantic
zstandard==0.26.0 ; python_version >= "3.9" \\
    --hash=sha256:22
"""


def test_lock_lines_are_read_as_normalised_pins(tmp_path):
    path = tmp_path / "requirements.lock"
    path.write_text(LOCK)
    assert read_lock(path) == {"mujoco": "4.2.0", "typing-extensions": "4.15.0", "zstandard": "0.26.0"}
    assert normalise("mcap_protobuf.Support") == "mcap-protobuf-support"


def test_a_changed_missing_or_unlocked_package_is_named(tmp_path):
    path = tmp_path / "requirements.lock"
    path.write_text(LOCK)
    same = compare(path, {"mujoco": "4.2.0", "typing-extensions": "4.15.0", "zstandard": "0.26.0", "glovebox": "0"})
    assert same.matches and "equal the lock (3)" in same.summary()
    assert same.digest == hashlib.sha256(LOCK.encode()).hexdigest()
    off = compare(path, {"mujoco": "4.1.0", "typing-extensions": "4.15.0", "ikpy": "3.4"})
    assert not off.matches
    assert off.changed == [("mujoco", "4.1.0", "4.2.0")] and off.missing == ["zstandard"]
    assert off.not_locked == ["ikpy"]
    assert "mujoco 4.1.0 (lock 4.2.0)" in off.summary() and "zstandard missing" in off.summary()


def test_this_environment_is_the_lock():
    """What setup.sh installed is exactly the lock: every locked package at its version, nothing else."""
    c = compare(lock_path())
    assert c.packages > 100
    assert c.matches, c.summary()


def test_version_names_the_lock_and_the_physics_engine():
    out = subprocess.run([sys.executable, "-m", "nodes.cli.main", "--version"], capture_output=True, text=True,
                         check=True).stdout
    digest = hashlib.sha256(lock_path().read_bytes()).hexdigest()[:12]
    assert f"sha256:{digest}" in out and "equal the lock" in out
    assert f"mujoco {read_lock(lock_path())['mujoco']}" in out
