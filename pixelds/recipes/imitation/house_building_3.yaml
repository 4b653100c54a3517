# Pure imitation on house_building_3: behaviour cloning of 50 expert episodes (45 train, 5 valid), equi_unet with
# 9 SE(2) copies of each demonstration, no online phase (the BC phase of recipes/finetune/house_building_3.yaml).
#   pixelds sweep recipes/imitation/house_building_3.yaml threads=1 --parallel 2 --out results/imitation/house_building_3
name: imitation-house_building_3
task: house_building_3
seed: 0
seeds: [0, 1, 2]
device: cpu
network: {arch: equi_unet}
algo: {name: bc, lr: 1.0e-3, batch_size: 16}
datasets:
  - path: outputs/datasets/finetune_house_building_3
    generate: {episodes: 50, workers: 2}
    permanent: true
augment: {copies: 9}
pretrain: {updates: 1500}
eval: {final_episodes: 100}
