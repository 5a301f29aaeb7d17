"""The pip-only stand-in for the ``ros2`` command line: ``run``, ``launch`` (``graph``: the graph
description both launchers read), ``bag`` and ``doctor`` (``./nl`` calls ``tools.nl_cli``).
``prepare``: what ``./nl up`` does before it launches the graph (data, a decoder, the run's parameters)."""
