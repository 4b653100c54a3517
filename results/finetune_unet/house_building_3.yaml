# Pretrain-then-finetune on house_building_3: pre-fill the buffer with 50 expert episodes (permanent), pretrain
# offline with ADET+Q*, then fine-tune online with the live expert guiding exploration.
# CPU-feasible settings (fast U-Net, 0.25 updates per environment step); sweep over 3 seeds with
#   pixelds sweep recipes/finetune/house_building_3.yaml
name: finetune-house_building_3
task: house_building_3
seed: 0
seeds: [0, 1, 2]
device: cpu
network: {arch: unet}
algo:
  name: adet_qstar
  lr: 2.0e-4
  ce_weight: 1.0
  batch_size: 16
datasets:
  - path: outputs/datasets/finetune_house_building_3
    generate: {episodes: 50, workers: 2}
    permanent: true
pretrain: {updates: 1200, lr: 1.0e-3}
online:
  episodes: 500
  workers: 1
  updates_per_step: 0.25
  eps_start: 0.2
  eps_end: 0.0
  eps_episodes: 300
eval: {every: 50, episodes: 50, final_episodes: 100}
checkpoint_every: 50
