"""Component library: declarative definitions (ports, parameters with units, equations)."""
from .base import Component, Param, Port
from .registry import COMPONENTS, by_keyword, by_letter, get

__all__ = ["Component", "Param", "Port", "COMPONENTS", "by_keyword", "by_letter", "get"]
