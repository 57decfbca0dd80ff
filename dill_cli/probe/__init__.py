"""Latent diagnostics: pairwise similarity of task and domain pairs, linear probes."""
