"""roa stage."""
