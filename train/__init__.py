"""Training and evaluation entry points (issues 5 and 6)."""
