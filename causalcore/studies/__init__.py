"""The studies of the thesis: diagnosis, the intervention study and its method registry, comparison, Table 4.1."""
