"""The package version, in a leaf module (the results store records it; ``hpsweep.__version__`` re-exports it)."""

__version__ = "0.3.0"
