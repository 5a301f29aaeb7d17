"""The training loop shared by the in-process trainer and the learner node (ROS-free).

  session   Session.step, the one loop (its drivers: Trainer, LiveLoop); evaluation cadence, finetune-threshold injection, the
            backlog while an evaluation is due, checkpoints and resume, the
            run's results CSV and summary
  matcher   FeedbackMatcher: which decoded window's feedback belongs to which
            transition (demonstrations and online episodes)
  summary   the end-of-run summary (summary.md, learning_curve.png)
  curves    the learning curve, drawn against the committed reference curves
  trainer   Trainer: the Session driven in-process with rollouts in its own envs
  train_cli the trainer's command line (`./nl learn`, `python -m neuroloop_nodes.loop.train_cli`)
  feedback  the trainer's online feedback source: simulated participant, decoder, matcher
  message_loop LiveLoop: the learner node's driver without ROS (episodes and feedback from topics)

The report page, its video and browser check are in ``report``; ``./nl up``'s preparation in
``tools.prepare``.
"""
