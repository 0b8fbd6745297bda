"""What a training run is made of: its config and the typed options behind every command's flags, the
run itself, its log, the curriculum, the greedy trial table, and the signal handling.
"""
