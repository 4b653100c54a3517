# Archived: the first house_building_3 recipe (recipes/finetune/house_building_3.yaml at commit 7c4e497), kept
# as the config of results/archive/finetune_unet/house_building_3.md and of the old-recipe arm of
# results/archive/ablation/house_building_3_online.md; superseded by recipes/finetune/house_building_3.yaml.
#   pixelds train results/archive/finetune_unet/house_building_3.yaml --out runs/finetune_unet_hb3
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
