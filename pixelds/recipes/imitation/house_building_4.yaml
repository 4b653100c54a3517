# Pure imitation on house_building_4: behaviour cloning of 50 expert episodes, equi_unet with the stage head, 49 SE(2)
# copies plus a fresh SE(2) transform of every sampled transition, half the sampled pick transitions re-laid out
# (free objects moved, results/ablation/house_building_4_relayout.md), 4000 updates: a 500-update warm-up, then the
# rate annealed linearly to 1e-5 (results/imitation/house_building_4.md, results/ablation/house_building_4_seed1.md).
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
augment: {copies: 49, per_batch: true, relayout: 0.5}
pretrain: {updates: 4000, warmup: 500, lr_end: 1.0e-5}
eval: {final_episodes: 100}
