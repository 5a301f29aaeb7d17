"""Experiments: the paper's ablations as sweeps, with honest statistics (ROS-free).

Modules (import them directly; this file stays import-free):
  sweep     the YAML sweep description and its expansion into trials
  trial     one trial: demonstrations (decoded once, cached), the Trainer, results
  store     the results store on disk: status, per-checkpoint parquet, provenance
  runner    parallel local processes (default) or a Ray cluster; resumable
  stats     per-seed summaries, paired comparisons vs Baseline, noise floor
  figures   the paper's figures (matplotlib, Agg)
  report    the generated Markdown report
  cli       ``python -m neuroloop_nodes.experiments.sweep_cli`` (console script ``neuroloop-sweep``)
"""
