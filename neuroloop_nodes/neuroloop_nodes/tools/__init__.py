"""The pip-only stand-in for the ``ros2`` command line: ``run``, ``launch`` (``graph``: the graph
description both launchers read), ``bag`` and ``doctor`` (``./nl`` calls ``tools.cli``)."""
