# Thesis section 4.3 (Fig. 4.2) at CPU scale on house_building_1: the seven algorithms from scratch and, as *_prefill
# variants, with 50 expert episodes in the buffer; equi_unet, 1500 episodes (results/thesis_cpu/house_building_1.md).
#   pixelds sweep recipes/thesis_cpu/4.3_house_building_1.yaml threads=1 --parallel 2 --out results/thesis_cpu/house_building_1
#   pixelds plot results/thesis_cpu/house_building_1 --metric train --window 100 --out results/thesis_cpu/house_building_1.png
name: thesis_cpu-4.3-house_building_1
task: house_building_1
seeds: [0, 1, 2]
device: cpu
# leak 0.01: the network every format-2 run of this comparison was made on (docs/networks.md).
network: {arch: equi_unet, leak: 0.01}
algo: {name: dqn, lr: 3.0e-4, gamma: 0.5}
buffer: {capacity: 100000}
online:
  episodes: 1500
  workers: 1
  updates_per_step: 0.125
  eps_start: 0.5
  eps_end: 0.0
  eps_episodes: 900
eval: {every: 500, episodes: 20, final_episodes: 100}
checkpoint_every: 100
variants:
  - {name: dqn, overrides: [algo.name=dqn]}
  - {name: dqn_qstar, overrides: [algo.name=dqn_qstar]}
  - {name: dqn_guided, overrides: [algo.name=dqn_guided]}
  - {name: dqn_qstar_guided, overrides: [algo.name=dqn_qstar_guided]}
  - {name: dagger, overrides: [algo.name=dagger]}
  - {name: adet, overrides: [algo.name=adet]}
  - {name: adet_qstar, overrides: [algo.name=adet_qstar]}
  - {name: dqn_prefill, overrides: [algo.name=dqn, "datasets=[{path: outputs/datasets/thesis_cpu_house_building_1, generate: {episodes: 50, workers: 2}, permanent: true}]"]}
  - {name: dqn_qstar_prefill, overrides: [algo.name=dqn_qstar, "datasets=[{path: outputs/datasets/thesis_cpu_house_building_1, generate: {episodes: 50, workers: 2}, permanent: true}]"]}
  - {name: dqn_guided_prefill, overrides: [algo.name=dqn_guided, "datasets=[{path: outputs/datasets/thesis_cpu_house_building_1, generate: {episodes: 50, workers: 2}, permanent: true}]"]}
  - {name: dqn_qstar_guided_prefill, overrides: [algo.name=dqn_qstar_guided, "datasets=[{path: outputs/datasets/thesis_cpu_house_building_1, generate: {episodes: 50, workers: 2}, permanent: true}]"]}
  - {name: dagger_prefill, overrides: [algo.name=dagger, "datasets=[{path: outputs/datasets/thesis_cpu_house_building_1, generate: {episodes: 50, workers: 2}, permanent: true}]"]}
  - {name: adet_prefill, overrides: [algo.name=adet, "datasets=[{path: outputs/datasets/thesis_cpu_house_building_1, generate: {episodes: 50, workers: 2}, permanent: true}]"]}
  - {name: adet_qstar_prefill, overrides: [algo.name=adet_qstar, "datasets=[{path: outputs/datasets/thesis_cpu_house_building_1, generate: {episodes: 50, workers: 2}, permanent: true}]"]}
