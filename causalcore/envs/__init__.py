"""The study environments and their two settings, frames, batched episode drivers, and the confusing MDP (chapter 2)."""
