"""``ptos demo``: the paper's campaign run over ROS (simulator, controller, recorder as
separate nodes, lockstep), analysed into figures, ``report.md`` and ``summary.json``."""
