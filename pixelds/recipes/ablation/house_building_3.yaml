# Ablation on house_building_3: network (equi_unet, unet) x SE(2) copies (9, 0) under behaviour cloning of the same
# 50 demonstrations, 1500 updates, 100 held-out episodes (results/ablation/house_building_3.md).
#   pixelds sweep recipes/ablation/house_building_3.yaml threads=1 --seeds 1 --parallel 2 --out results/ablation/house_building_3
name: ablation-house_building_3
task: house_building_3
seed: 0
seeds: [0]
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
variants:
  - {name: equi_aug, overrides: []}
  - {name: equi_noaug, overrides: [augment.copies=0]}
  - {name: unet_aug, overrides: [network.arch=unet]}
  - {name: unet_noaug, overrides: [network.arch=unet, augment.copies=0]}
