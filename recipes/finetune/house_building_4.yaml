# Pretrain-then-finetune on house_building_4 with what made the house-building tasks learn (README "Measured results"):
# the rotation-equivariant U-Net, 9 SE(2) copies of each of the 45 training demonstrations (5 of the 50 are
# the dataset's validation split), behaviour-cloning pretraining, then DAgger online: the learner acts,
# the live expert labels every visited state, and the map-wide cross-entropy trains on all of them.
# A stage head (network.stage_head, algo.stage_weight 1) regresses tau* from the invariant global context:
# without it, behaviour cloning could not tell 'the cube pair is built, take the brick' (tau* 8) from the
# first step (tau* 10) in new scenes and took a cube half the time.
#   pixelds sweep recipes/finetune/house_building_4.yaml threads=1 --parallel 2 --out results/finetune/house_building_4
name: finetune-house_building_4
task: house_building_4
seed: 0
seeds: [0, 1, 2]
device: cpu
network: {arch: equi_unet, stage_head: true}
algo: {name: dagger, lr: 3.0e-4, batch_size: 16, stage_weight: 1.0}
datasets:
  - path: outputs/datasets/finetune_house_building_4
    generate: {episodes: 50, workers: 2}
    permanent: true
augment: {copies: 9}
pretrain: {updates: 2500, algo: bc, lr: 1.0e-3}
online:
  episodes: 300
  workers: 1
  updates_per_step: 0.5
  eps_start: 0.0          # DAgger: the learner's own actions; the expert only labels
  eps_end: 0.0
  eps_episodes: 1
eval: {every: 50, episodes: 50, final_episodes: 100}
checkpoint_every: 50
