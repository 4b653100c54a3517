# Ablation on house_building_4 (results/ablation/house_building_4.md): behaviour cloning of the same 50 expert
# episodes as recipes/imitation/house_building_4.yaml (equi_unet with the stage head, 2500 updates), with
# 9 or 49 stored SE(2) copies per demonstration episode. The diagnosis found a generalisation gap (the
# brick-or-cube choice is right on 27/30 training scenes and 15/30 held-out ones): more copies test
# whether more scene diversity closes it.
#   pixelds sweep recipes/ablation/house_building_4.yaml threads=1 --seeds 1 --variants copies49 --out results/ablation/house_building_4
name: ablation-house_building_4
task: house_building_4
seed: 0
seeds: [0]
device: cpu
network: {arch: equi_unet, stage_head: true}
algo: {name: bc, lr: 1.0e-3, batch_size: 16, stage_weight: 1.0}
datasets:
  - path: outputs/datasets/finetune_house_building_4
    generate: {episodes: 50, workers: 2}
    permanent: true
augment: {copies: 9}
pretrain: {updates: 2500}
eval: {final_episodes: 100}
variants:
  - {name: copies9, overrides: [augment.copies=9]}
  - {name: copies49, overrides: [augment.copies=49]}
