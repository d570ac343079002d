"""metacirc: 0D cardiovascular models, their metamodels and what they are used for."""

__version__ = "0.1.0"
