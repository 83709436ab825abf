"""Bond-graph elements and their constitutive laws (being split by family)."""

from .base import *  # noqa: F401,F403
from .base import __all__  # noqa: F401
