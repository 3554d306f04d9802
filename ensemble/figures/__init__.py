"""Figures: each module reads tables (pandas) and returns a matplotlib Figure."""
