# Thesis section 4.3 (Fig. 4.2) at CPU scale on house_building_1: the seven algorithms of thesis table 5.1 from
# scratch (no demonstrations; the live expert only where an algorithm uses it: Q* targets, guidance,
# labels), then the same seven with the buffer pre-filled from 50 expert episodes (the thesis's future-work
# mode, variants *_prefill). Thesis settings kept: gamma 0.5, batch 32 for the DQN variants and 16 for the
# others (the algorithm default), a 100k buffer, epsilon 0.5 -> 0 over the first 60% of the episodes.
# Chosen for this CPU: the equivariant equi_unet (the fastest network that learns these tasks here: 17 ms
# per greedy action, 0.28 s per batch-16 update on 2 threads), 1500 episodes, one simulator, and 0.125
# updates per environment step (about 1,300 updates a run) so that one run takes about half an hour on one
# core: a sweep of 42 runs is then ~10 core-hours and spans sessions. With so few updates, Adam lr 3e-4
# (the thesis's 5e-6 was for 10k-25k episodes and an update every step on a GPU).
#   pixelds sweep recipes/thesis_cpu/4.3_house_building_1.yaml threads=1 --parallel 2 --out results/thesis_cpu/house_building_1
#   pixelds plot results/thesis_cpu/house_building_1 --metric train --window 100 --out results/thesis_cpu/house_building_1.png
name: thesis_cpu-4.3-house_building_1
task: house_building_1
seeds: [0, 1, 2]
device: cpu
network: {arch: equi_unet}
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
