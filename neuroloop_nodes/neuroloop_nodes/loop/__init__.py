"""The training loop shared by the in-process trainer and the learner node (ROS-free).

  session   Session: evaluation cadence, finetune-threshold injection, the
            backlog while an evaluation is due, checkpoints and resume, the
            run's results CSV and summary
  matcher   FeedbackMatcher: which decoded window's feedback belongs to which
            transition (demonstrations and online episodes)
  report    the end-of-run summary (summary.md, learning_curve.png)
  prepare   what `./nl up` does before it launches the graph (data, a decoder, the run's parameters)
  trainer   Trainer: the Session driven in-process with rollouts in its own envs
  train_cli the trainer's command line (`./nl learn`, `python -m neuroloop_nodes.loop.train_cli`)
  inprocess the closed loop in one process: trainer, simulated participant, decoder, matcher
  live      LiveLoop: the learner node's logic without ROS
"""
