"""graphcal's version, in a module of its own so that io/ can name it without importing the package's face."""

__version__ = "0.1.0"
