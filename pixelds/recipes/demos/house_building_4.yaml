# How few demonstrations suffice on house_building_4: recipes/imitation/house_building_4.yaml (re-layout included)
# with behaviour cloning on the first 1, 5, 10, 25 or all 45 train-split episodes of the same 50-episode dataset (5
# are its valid split, which behaviour cloning does not use); updates, copies and evaluation unchanged
# (results/demos.md).
#   pixelds sweep recipes/demos/house_building_4.yaml threads=1 --parallel 2 --out results/demos/house_building_4
name: demos-house_building_4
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
variants:
  - {name: demos_01, overrides: ["datasets=[{path: outputs/datasets/finetune_house_building_4, generate: {episodes: 50, workers: 2}, permanent: true, max_episodes: 1}]"]}
  - {name: demos_05, overrides: ["datasets=[{path: outputs/datasets/finetune_house_building_4, generate: {episodes: 50, workers: 2}, permanent: true, max_episodes: 5}]"]}
  - {name: demos_10, overrides: ["datasets=[{path: outputs/datasets/finetune_house_building_4, generate: {episodes: 50, workers: 2}, permanent: true, max_episodes: 10}]"]}
  - {name: demos_25, overrides: ["datasets=[{path: outputs/datasets/finetune_house_building_4, generate: {episodes: 50, workers: 2}, permanent: true, max_episodes: 25}]"]}
  - {name: demos_50, overrides: ["datasets=[{path: outputs/datasets/finetune_house_building_4, generate: {episodes: 50, workers: 2}, permanent: true}]"]}
  # Tried for the every-seed goal, on the recipe before re-layout (pinned off here so that they rerun what was
  # measured): all 50 episodes (valid split included) and the best of the networks after every 250 updates on 50
  # selection seeds, neither lifted the low seeds (results/ablation/house_building_4_select.md); re-layout did, and
  # is the recipe's default since (results/ablation/house_building_4_relayout.md).
  - {name: demos_50_select, overrides: ["datasets=[{path: outputs/datasets/finetune_house_building_4, generate: {episodes: 50, workers: 2}, permanent: true, split: all}]", pretrain.select_every=250, eval.valid_episodes=50, augment.relayout=0]}
  - {name: demos_50_no_relayout, overrides: ["datasets=[{path: outputs/datasets/finetune_house_building_4, generate: {episodes: 50, workers: 2}, permanent: true}]", augment.relayout=0]}
