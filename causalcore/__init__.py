"""Causal confusion in imitation learning: the library (no Prefect). Subpackages, each importing only from those before it:
envs -> data -> imitation -> search -> representation -> studies -> plots."""
