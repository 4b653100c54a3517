# Pretrain-then-finetune on house_building_4 (results/ablation/house_building_4.md). Behaviour cloning as in
# recipes/imitation/house_building_4.yaml (equivariant U-Net with a stage head, 49 SE(2) copies of each of
# the 45 training demonstrations, FiLM after leaky ReLUs, a 500-update warm-up), then DAgger online: the
# learner acts, the live expert labels every visited state, and the map-wide cross-entropy trains on all
# of them. Half of every online batch comes from those labelled states (algo.expert_fraction 0.5), each
# moved by a fresh SE(2) transform (augment.per_batch_online). What DAgger fixes here is the first pick:
# 'take a cube' and 'the pair stands, take the brick' differ by two cubes one block apart instead of at
# least 1.8, which 45 scenes do not teach; every online episode brings a new scene with the expert's labels.
# The held-out success of DAgger's arg-max moves by 20 points between evaluations (92, 92, 92, then 72%
# on seed 2 with flat losses), so the run keeps the network that does best on 50 selection episodes.
#   pixelds sweep recipes/finetune/house_building_4.yaml threads=1 --parallel 2 --out results/finetune/house_building_4_49copies
name: finetune-house_building_4
task: house_building_4
seed: 0
seeds: [0, 1, 2]
device: cpu
network: {arch: equi_unet, stage_head: true, film_after_relu: true, leaky_relu: 0.01}
algo: {name: dagger, lr: 3.0e-4, batch_size: 16, stage_weight: 1.0, expert_fraction: 0.5}
datasets:
  - path: outputs/datasets/finetune_house_building_4
    generate: {episodes: 50, workers: 2}
    permanent: true
augment: {copies: 49, per_batch_online: true}
pretrain: {updates: 2500, algo: bc, lr: 1.0e-3, warmup: 500}
online:
  episodes: 500
  workers: 1
  updates_per_step: 0.5
  eps_start: 0.0          # DAgger: the learner's own actions; the expert only labels
  eps_end: 0.0
  eps_episodes: 1
eval: {every: 100, episodes: 50, final_episodes: 100, valid_episodes: 50}
checkpoint_every: 50
