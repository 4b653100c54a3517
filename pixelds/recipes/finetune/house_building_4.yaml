# Pretrain-then-finetune on house_building_4: equi_unet with the stage head, 49 SE(2) copies, behaviour cloning with a
# warm-up, 500 online DAgger episodes, reporting the best network on 50 selection seeds (results/finetune/house_building_4.md).
#   pixelds sweep recipes/finetune/house_building_4.yaml threads=1 --parallel 3 --out results/finetune/house_building_4
#   pixelds plot results/finetune/house_building_4 --out results/finetune/house_building_4.png
name: finetune-house_building_4
task: house_building_4
seed: 0
seeds: [0, 1, 2]
device: cpu
network: {arch: equi_unet, stage_head: true}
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
