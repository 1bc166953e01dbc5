"""What the robot makes of its rangefinder readings: clusters, circle fits, tracks.

Pure NumPy, below the planners and above the paper's method: nothing here reads the
simulator's state.
"""
