from typing import Any

def register(evaluated: bool = True) -> None:
    """Registers the ``sdf`` texture with Mitsuba 3 for the current variant."""

SdfTexture: Any
