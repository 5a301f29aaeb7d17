# Committed results, kept as data (loop/summary.py reads them); see `note`.
note: 'The committed Baseline curves a run''s summary is compared with where no reference curve of config/reference_curves.yaml
  applies (loop/summary.py): Baseline (demonstrations, no neural signal), the synthetic passive set, reference profile,
  eval success against env steps. Keyed by the update schedule (10 gradient steps every `schedule_every` online
  episodes) and the injected demonstration steps, which tell generator v1''s 324 passive episodes (16,200 steps;
  every result committed before 2026-12-17) from v2''s 519 (25,950 steps). Another key: no comparison.'
sources: {'every 20, v1': 'seed 1, run ref-baseline-s1 of docs/results/parity/run.sh, every 50k; first 0.1 at 440k
    (the reference implementation''s Baseline at 380k)', 'every 4, v1': 'the mean of seeds 1-3, runs ref-baseline-every4-s{1,2,3}
    (docs/results/effect/schedule_every4.csv), every 10k up to 150k', v2: 'docs/results/effect/generator_v2.csv
    (in-process runs, neuroloop profile)'}
curves:
- schedule_every: 20
  injected_steps: 16200
  label: generator-v1 data, paper schedule, seed 1
  first_0_5: not by 500k
  env_steps: [0, 50000, 100000, 150000, 200000, 250000, 300000, 350000, 400000, 450000, 500000]
  success: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.08, 0.12]
- schedule_every: 4
  injected_steps: 16200
  label: generator-v1 data, 10 gradient steps every 4 episodes, mean of 3 seeds
  first_0_5: 110k-130k
  env_steps: [0, 60000, 70000, 80000, 90000, 100000, 110000, 120000, 130000, 140000, 150000]
  success: [0.0, 0.0, 0.03, 0.07, 0.05, 0.28, 0.43, 0.48, 0.52, 0.68, 0.71]
- schedule_every: 20
  injected_steps: 25950
  label: default data (generator v2), paper schedule, mean of seeds 1-2
  first_0_5: at 515k-548k (3 seeds, median 528k)
  env_steps: [0, 50000, 100000, 150000, 200000, 250000, 300000, 350000, 400000, 450000, 500000, 520000, 530000,
    550000, 600000]
  success: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.08, 0.14, 0.34, 0.32, 0.4, 0.64, 0.44, 0.52]
- schedule_every: 4
  injected_steps: 25950
  label: default data (generator v2), 10 gradient steps every 4 episodes, seed 1
  first_0_5: at 97.5k
  env_steps: [0, 30000, 40000, 50000, 60000, 70000, 80000, 90000, 100000, 110000, 120000, 130000, 140000, 150000]
  success: [0.0, 0.0, 0.0, 0.0, 0.0, 0.08, 0.32, 0.2, 0.6, 0.6, 0.76, 0.8, 0.8, 0.72]
