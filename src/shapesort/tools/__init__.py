"""What a user does with a trained model or a run: ONNX export, recordings, plots, and the keyboard game."""
