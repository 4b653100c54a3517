# Pure imitation on house_building_4: behaviour cloning of 50 expert episodes (45 train, 5 valid) with no online
# phase. Shows what the demonstrations alone give; recipes/finetune/house_building_4.yaml adds the online phase.
# What it takes (results/ablation/house_building_4.md): the rotation-equivariant U-Net with a stage head
# (tau* regressed from the invariant global context, so it has to carry how far the house is), 49 SE(2)
# copies of every demonstration episode (9 made 59%, 49 made 74% on seed 0), FiLM after the decoder's
# leaky ReLUs and a 500-update learning-rate warm-up: without them seeds 1 and 2 went flat or diverged; and a
# fresh SE(2) transform of every sampled transition at every update on top of the stored copies
# (augment.per_batch): it fits the 45 training scenes less and new scenes better.
# Measured (ablation variant copies49_leaky_warm_fresh, this exact config): 85%, 68%, 94% on seeds 0-2,
# 82.3% over 300 test episodes; without fresh transforms 56%, 75%, 70% (seeds 0 and 1 without the warm-up).
# The finetune recipe's pretraining predates the fresh transforms (it adds them online only).
#   pixelds sweep recipes/imitation/house_building_4.yaml threads=1 --parallel 2 --out results/imitation/house_building_4
name: imitation-house_building_4
task: house_building_4
seed: 0
seeds: [0, 1, 2]
device: cpu
network: {arch: equi_unet, stage_head: true, film_after_relu: true, leaky_relu: 0.01}
algo: {name: bc, lr: 1.0e-3, batch_size: 16, stage_weight: 1.0}
datasets:
  - path: outputs/datasets/finetune_house_building_4
    generate: {episodes: 50, workers: 2}
    permanent: true
augment: {copies: 49, per_batch: true}
pretrain: {updates: 2500, warmup: 500}
eval: {final_episodes: 100}
