"""Every exception class perception defines derives from GloveboxError (one error hierarchy), so a
caller catches bad input with one except clause and the nodes reply with the reason."""

from __future__ import annotations

import importlib
import inspect
import pkgutil

import perception
from msgs.errors import GloveboxError


def _perception_modules():
    for info in pkgutil.walk_packages(perception.__path__, "perception."):
        yield importlib.import_module(info.name)


def test_every_perception_exception_is_a_glovebox_error():
    found = []
    for module in _perception_modules():
        for name, cls in inspect.getmembers(module, inspect.isclass):
            if cls.__module__ == module.__name__ and issubclass(cls, BaseException):
                found.append(name)
                assert issubclass(cls, GloveboxError), f"{module.__name__}.{name} does not derive from GloveboxError"
    assert "CameraConfigError" in found  # the walk saw the camera sources
