"""The preset registry, as package data (``localbt.presets_data`` in the wheel)."""
