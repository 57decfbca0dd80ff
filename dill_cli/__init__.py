"""dill: Domain-Invariant Latent Lookahead toolkit."""

__version__ = "0.1.0"
