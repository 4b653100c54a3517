# Pure imitation on house_building_4: behaviour cloning of 50 expert episodes (45 train, 5 valid) with no online phase,
# on the rotation-equivariant U-Net with 9 SE(2) copies of every demonstration episode. Shows what the
# demonstrations alone give; recipes/finetune/house_building_4.yaml adds the online phase.
#   pixelds sweep recipes/imitation/house_building_4.yaml threads=1 --parallel 2 --out results/imitation/house_building_4
name: imitation-house_building_4
task: house_building_4
seed: 0
seeds: [0, 1, 2]
device: cpu
network: {arch: equi_unet}
algo: {name: bc, lr: 1.0e-3, batch_size: 16}
datasets:
  - path: outputs/datasets/finetune_house_building_4
    generate: {episodes: 50, workers: 2}
    permanent: true
augment: {copies: 9}
pretrain: {updates: 2500}
eval: {final_episodes: 100}
