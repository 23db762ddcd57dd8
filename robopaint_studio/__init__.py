"""robopaint_studio: glove demonstrations to robot training data."""

__version__ = "0.1.0"
