"""mmlib: the numeric core of mmdesigner (macro-micro laser robots and dual-arm carrying)."""

__version__ = "0.1.0"
