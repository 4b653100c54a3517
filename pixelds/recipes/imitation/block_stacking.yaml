# Pure imitation on block_stacking: behaviour cloning of 50 expert episodes (45 train, 5 valid), equi_unet with
# 9 SE(2) copies of each demonstration, no online phase (results/imitation/block_stacking.md).
#   pixelds sweep recipes/imitation/block_stacking.yaml threads=1 --parallel 2 --out results/imitation/block_stacking
name: imitation-block_stacking
task: block_stacking
seed: 0
seeds: [0, 1, 2]
device: cpu
network: {arch: equi_unet}
algo: {name: bc, lr: 1.0e-3, batch_size: 16}
datasets:
  - path: outputs/datasets/finetune_block_stacking
    generate: {episodes: 50, workers: 2}
    permanent: true
augment: {copies: 9}
pretrain: {updates: 1000}
eval: {final_episodes: 100}
