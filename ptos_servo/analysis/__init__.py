"""Analysis of recorded runs: per-move metrics against the physical limit, and figures.

Pure (numpy, matplotlib with the Agg backend, mcap); importing it never loads rclpy.
Modules: :mod:`.run_data` (RunData from a Trace or a bag), :mod:`.moves` (moves and their
metrics), :mod:`.figures` (the paper's four-panel figures and the dq panel of Fig. 13).
"""
