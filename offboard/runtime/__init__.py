"""The I/O shell: loops, logs and run folders (the math objects are owned here, never the reverse)."""
