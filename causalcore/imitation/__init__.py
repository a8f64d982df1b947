"""Imitators and how they are trained: the graph-conditional MLP, the Atari CNN, BC, DAgger, GAIL, dropout."""
