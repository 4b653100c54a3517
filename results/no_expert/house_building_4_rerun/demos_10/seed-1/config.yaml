name: no_expert-house_building_4-demos_10
seed: 1
device: cpu
threads: 2
task: house_building_4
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
  stage_head: true
  leak: 0.1
init: ''
algo:
  name: bc
  lr: 0.0003
  gamma: 0.5
  batch_size: 16
  target_update: 100
  ce_weight: 0.1
  temperature: null
  margin: 0.1
  expert_fraction: null
  grad_clip: 10.0
  stage_weight: 1.0
datasets:
- path: outputs/datasets/finetune_house_building_4
  generate:
    episodes: 50
    seed_start: 0
    workers: 2
    keep_failures: false
  max_episodes: 10
  split: train
  permanent: true
buffer:
  capacity: 100000
  prioritized: false
augment:
  copies: 49
  max_shift: 10
  online: false
  per_batch: true
  per_batch_online: false
  relayout: 0.5
  relayout_places: true
pretrain:
  updates: 4000
  algo: null
  lr: 0.001
  checkpoint_every: 200
  warmup: 500
  lr_end: 1.0e-05
  select_every: 0
online:
  episodes: 1000
  workers: 1
  updates_per_step: 0.25
  expert_access: false
  exploration: sample
  eps_start: 0.3
  eps_end: 0.1
  eps_episodes: 1000
  noise_c: 0.1
  seed_start: 501000000
  lr_end: 1.0e-05
  self_imitation: true
  keep_optimal_actions: false
  ema: 0.995
eval:
  every: 100
  episodes: 50
  final_episodes: 100
  seed_start: 1000000000
  valid_episodes: 0
  valid_seed_start: 1500000000
checkpoint_every: 100
save_buffer: true
seeds:
- 0
- 1
- 2
variants:
- name: demos_50
  overrides: []
- name: demos_10
  overrides:
  - 'datasets=[{path: outputs/datasets/finetune_house_building_4, generate: {episodes:
    50, workers: 2}, permanent: true, max_episodes: 10}]'
- name: demos_05
  overrides:
  - 'datasets=[{path: outputs/datasets/finetune_house_building_4, generate: {episodes:
    50, workers: 2}, permanent: true, max_episodes: 5}]'
- name: demos_05_long
  overrides:
  - 'datasets=[{path: outputs/datasets/finetune_house_building_4, generate: {episodes:
    50, workers: 2}, permanent: true, max_episodes: 5}]'
  - online.episodes=1500
  - online.eps_episodes=1500
