"""Scenes: the validated scene description (YAML), the random scene sampler and the shipped scene sets."""
