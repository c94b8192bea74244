"""linear stage."""
