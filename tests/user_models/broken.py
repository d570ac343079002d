"""A user module that fails on import."""

raise ImportError("this module needs a package that is not installed")
