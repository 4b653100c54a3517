# Pure imitation on house_building_4: behaviour cloning of 50 expert episodes (45 train, 5 valid) with no online phase,
# on the rotation-equivariant U-Net with 9 SE(2) copies of every demonstration episode. Shows what the
# demonstrations alone give; recipes/finetune/house_building_4.yaml adds the online phase.
# A stage head (network.stage_head, algo.stage_weight 1) regresses tau* from the invariant global context:
# without it, behaviour cloning could not tell 'the cube pair is built, take the brick' (tau* 8) from the
# first step (tau* 10) in new scenes and took a cube half the time.
#   pixelds sweep recipes/imitation/house_building_4.yaml threads=1 --parallel 2 --out results/imitation/house_building_4
name: imitation-house_building_4
task: house_building_4
seed: 0
seeds: [0, 1, 2]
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
