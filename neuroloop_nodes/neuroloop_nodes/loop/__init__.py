"""The training loop shared by the in-process trainer and the learner node (ROS-free).

  session   Session: evaluation cadence, finetune-threshold injection, the
            backlog while an evaluation is due, checkpoints and resume, the
            run's results CSV and summary
  matcher   FeedbackMatcher: which decoded window's feedback belongs to which
            transition (demonstrations and online episodes)
  report    the end-of-run summary (summary.md, learning_curve.png)
  prepare   what `./nl up` does before it launches the graph (data, a decoder, the run's parameters)
"""
