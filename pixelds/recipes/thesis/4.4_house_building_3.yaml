# Thesis section 4.4 on house_building_3: the four network architectures with DQN+Q*+guided (thesis Fig. 4.4), the thesis's
# hyper-parameters, 5 seeds. GPU-scale, not run on the project's CPU.
#   pixelds sweep recipes/thesis/4.4_house_building_3.yaml --parallel K
#   pixelds plot runs/thesis-4.4-house_building_3 --out runs/thesis-4.4-house_building_3.png
name: thesis-4.4-house_building_3
task: house_building_3
seeds: [0, 1, 2, 3, 4]
device: auto
network: {arch: fcn_dynamic_pyramid}
algo: {name: dqn_qstar_guided, lr: 5.0e-6, gamma: 0.5}
buffer: {capacity: 100000}
online:
  episodes: 25000
  workers: 5
  updates_per_step: 1.0
  eps_start: 0.5
  eps_end: 0.0
  eps_episodes: 20000
eval: {every: 1000, episodes: 50, final_episodes: 100}
checkpoint_every: 500
variants:
  - {name: fcn_inhand, overrides: [network.arch=fcn_inhand]}
  - {name: fcn_inhand_global, overrides: [network.arch=fcn_inhand_global]}
  - {name: fcn_dynamic, overrides: [network.arch=fcn_dynamic]}
  - {name: fcn_dynamic_pyramid, overrides: [network.arch=fcn_dynamic_pyramid]}
