"""Host tools and double-precision reference model for the four-Mecanum-wheel robot."""

__version__ = "0.1.0"
