"""Frames as causal variables: the VAE, its latents, and the mutual-information estimator that probes them."""
