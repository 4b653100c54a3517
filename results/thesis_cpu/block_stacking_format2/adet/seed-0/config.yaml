name: thesis_cpu-4.3-block_stacking-adet
seed: 0
device: cpu
threads: 1
task: block_stacking
env:
  pixels: 90
  workspace_size: 0.3
  num_rotations: 8
  in_hand_size: 24
  random_yaw: true
  max_steps: null
  num_cubes: null
network:
  arch: equi_unet
  height_scale: 0.1
  unet_channels: 16
  unet_depth: 4
  dueling: true
  stage_head: false
  leak: 0.01
init: ''
algo:
  name: adet
  lr: 0.0003
  gamma: 0.5
  batch_size: null
  target_update: 100
  ce_weight: 0.1
  temperature: null
  margin: 0.1
  expert_fraction: null
  grad_clip: 10.0
  stage_weight: 0.0
datasets: []
buffer:
  capacity: 100000
  prioritized: false
augment:
  copies: 0
  max_shift: 10
  online: false
  per_batch: false
  per_batch_online: false
pretrain:
  updates: 0
  algo: null
  lr: null
  checkpoint_every: 200
  warmup: 0
online:
  episodes: 1500
  workers: 1
  updates_per_step: 0.125
  expert_access: true
  exploration: auto
  eps_start: 0.5
  eps_end: 0.0
  eps_episodes: 900
  noise_c: 0.1
  seed_start: 500000000
  lr_end: null
eval:
  every: 500
  episodes: 20
  final_episodes: 100
  seed_start: 1000000000
  valid_episodes: 0
  valid_seed_start: 1500000000
checkpoint_every: 100
save_buffer: false
seeds:
- 0
- 1
- 2
variants:
- name: dqn
  overrides:
  - algo.name=dqn
- name: dqn_qstar
  overrides:
  - algo.name=dqn_qstar
- name: dqn_guided
  overrides:
  - algo.name=dqn_guided
- name: dqn_qstar_guided
  overrides:
  - algo.name=dqn_qstar_guided
- name: dagger
  overrides:
  - algo.name=dagger
- name: adet
  overrides:
  - algo.name=adet
- name: adet_qstar
  overrides:
  - algo.name=adet_qstar
- name: dqn_prefill
  overrides:
  - algo.name=dqn
  - 'datasets=[{path: outputs/datasets/thesis_cpu_block_stacking, generate: {episodes:
    50, workers: 2}, permanent: true}]'
- name: dqn_qstar_prefill
  overrides:
  - algo.name=dqn_qstar
  - 'datasets=[{path: outputs/datasets/thesis_cpu_block_stacking, generate: {episodes:
    50, workers: 2}, permanent: true}]'
- name: dqn_guided_prefill
  overrides:
  - algo.name=dqn_guided
  - 'datasets=[{path: outputs/datasets/thesis_cpu_block_stacking, generate: {episodes:
    50, workers: 2}, permanent: true}]'
- name: dqn_qstar_guided_prefill
  overrides:
  - algo.name=dqn_qstar_guided
  - 'datasets=[{path: outputs/datasets/thesis_cpu_block_stacking, generate: {episodes:
    50, workers: 2}, permanent: true}]'
- name: dagger_prefill
  overrides:
  - algo.name=dagger
  - 'datasets=[{path: outputs/datasets/thesis_cpu_block_stacking, generate: {episodes:
    50, workers: 2}, permanent: true}]'
- name: adet_prefill
  overrides:
  - algo.name=adet
  - 'datasets=[{path: outputs/datasets/thesis_cpu_block_stacking, generate: {episodes:
    50, workers: 2}, permanent: true}]'
- name: adet_qstar_prefill
  overrides:
  - algo.name=adet_qstar
  - 'datasets=[{path: outputs/datasets/thesis_cpu_block_stacking, generate: {episodes:
    50, workers: 2}, permanent: true}]'
