"""mmlib: the numeric core of mmdesigner (macro-micro laser robots and dual-arm carrying)."""

__version__ = "0.2.0"  # (a wheel of the same version does not replace an installed one)
