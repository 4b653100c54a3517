# Pure imitation on house_building_1: behaviour cloning of 50 expert episodes (45 train, 5 valid), equi_unet with
# 9 SE(2) copies of each demonstration, no online phase (results/imitation/house_building_1.md).
#   pixelds sweep recipes/imitation/house_building_1.yaml threads=1 --parallel 2 --out results/imitation/house_building_1
name: imitation-house_building_1
task: house_building_1
seed: 0
seeds: [0, 1, 2]
device: cpu
network: {arch: equi_unet}
algo: {name: bc, lr: 1.0e-3, batch_size: 16}
datasets:
  - path: outputs/datasets/finetune_house_building_1
    generate: {episodes: 50, workers: 2}
    permanent: true
augment: {copies: 9}
pretrain: {updates: 1000}
eval: {final_episodes: 100}
