"""Learning algorithms; they know nothing of environments or buffers."""
