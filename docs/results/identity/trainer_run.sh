# usage: trainer_run.sh TREE MODULE OUT (the venv: this checkout's)
venv="$(cd "$(dirname "$0")/../../.." && pwd)/.venv"
cd $1
PYTHONPATH=neuroloop_nodes "$venv/bin/python" -m $2 train --out $3 --no-progress \
  --set total_steps=6000 --set seed=3 --set torch_threads=1 --set schedule.unit=episodes --set schedule.every=4 \
  --set schedule.gradient_steps=10 --set eval.every_steps=2000 --set eval.n_episodes=5 \
  --set demos.source=expert --set demos.n_expert_episodes=20 --set demos.granularity=ternary \
  --set augmentation.condition=all --set augmentation.labels=shuffled --set checkpoint_every_steps=3000
