"""The learner: DDPG + HER + prioritised replay with neural augmentation (ROS-free).

Import the pieces from their modules (``agent.learner.Learner``,
``agent.config.LearnerConfig``; the in-process trainer that drives it is
``loop.trainer.Trainer``); this package
file stays import-free so ``import neuroloop_nodes.agent.config`` is cheap.
"""
