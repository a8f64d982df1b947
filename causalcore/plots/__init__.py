"""Figures as pure functions of DataFrames read from Parquet."""
