"""The files a run leaves: atomic writes, the model and checkpoint formats, and the run lock."""
