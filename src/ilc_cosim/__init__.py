"""ilc-cosim: iterative learning control by co-simulation."""

__version__ = "0.1.0"
