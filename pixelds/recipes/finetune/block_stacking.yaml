# Pretrain-then-finetune on block_stacking: 50 expert episodes pre-fill the buffer, offline ADET+Q* on the fast
# U-Net, then 500 online episodes with expert-guided exploration (results/finetune/block_stacking.md).
#   pixelds sweep recipes/finetune/block_stacking.yaml threads=1 --parallel 2 --out results/finetune/block_stacking
#   pixelds plot results/finetune/block_stacking --out results/finetune/block_stacking.png
name: finetune-block_stacking
task: block_stacking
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
  - path: outputs/datasets/finetune_block_stacking
    generate: {episodes: 50, workers: 2}
    permanent: true
pretrain: {updates: 500, lr: 1.0e-3}
online:
  episodes: 500
  workers: 1
  updates_per_step: 0.25
  eps_start: 0.2
  eps_end: 0.0
  eps_episodes: 300
eval: {every: 50, episodes: 50, final_episodes: 100}
checkpoint_every: 50
