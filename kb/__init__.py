"""The shipped knowledge base, as package data (``localbt.kb_data`` in the wheel)."""
