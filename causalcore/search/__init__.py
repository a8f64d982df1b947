"""Causal graphs and the searches over them: the linear graph model, Algorithms 1-3, variational discovery."""
