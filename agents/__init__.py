"""Controllers and learned policies for the braking environments (issues 5 and 6)."""
