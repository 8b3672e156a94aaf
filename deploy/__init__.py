"""deploy: choose a controller for a requirement and write its datasheet."""
