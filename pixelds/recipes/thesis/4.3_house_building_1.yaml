# Thesis section 4.3 on house_building_1: the seven algorithms of table 5.1 from scratch with the thesis's hyper-parameters
# and its proposed network (d), 5 seeds. GPU-scale (10k-25k episodes per run), not run on the project's CPU.
# ADET's softmax is the thesis's plain one (temperature 1), not the package default 0.1.
#   pixelds sweep recipes/thesis/4.3_house_building_1.yaml --parallel K
#   pixelds plot runs/thesis-4.3-house_building_1 --out runs/thesis-4.3-house_building_1.png
name: thesis-4.3-house_building_1
task: house_building_1
seeds: [0, 1, 2, 3, 4]
device: auto
network: {arch: fcn_dynamic_pyramid}
algo: {name: dqn, lr: 5.0e-6, gamma: 0.5}
buffer: {capacity: 100000}
online:
  episodes: 15000
  workers: 5
  updates_per_step: 1.0
  eps_start: 0.5
  eps_end: 0.0
  eps_episodes: 10000
eval: {every: 1000, episodes: 50, final_episodes: 100}
checkpoint_every: 500
variants:
  - {name: dqn, overrides: [algo.name=dqn]}
  - {name: dqn_qstar, overrides: [algo.name=dqn_qstar]}
  - {name: dqn_guided, overrides: [algo.name=dqn_guided]}
  - {name: dqn_qstar_guided, overrides: [algo.name=dqn_qstar_guided]}
  - {name: dagger, overrides: [algo.name=dagger]}
  - {name: adet, overrides: [algo.name=adet, algo.temperature=1.0]}
  - {name: adet_qstar, overrides: [algo.name=adet_qstar, algo.temperature=1.0]}
