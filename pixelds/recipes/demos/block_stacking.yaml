# How few demonstrations suffice on block_stacking: recipes/imitation/block_stacking.yaml with behaviour cloning
# on the first 1, 5, 10, 25 or all 45 train-split episodes of the same 50-episode dataset (5 are its valid split,
# which behaviour cloning does not use); updates, copies and evaluation unchanged (results/demos.md).
#   pixelds sweep recipes/demos/block_stacking.yaml threads=1 --parallel 2 --out results/demos/block_stacking
name: demos-block_stacking
task: block_stacking
seed: 0
seeds: [0, 1, 2]
device: cpu
# leak 0.01: the network this curve's first runs were made on, kept so that every point uses one network.
network: {arch: equi_unet, leak: 0.01}
algo: {name: bc, lr: 1.0e-3, batch_size: 16}
datasets:
  - path: outputs/datasets/finetune_block_stacking
    generate: {episodes: 50, workers: 2}
    permanent: true
augment: {copies: 9}
pretrain: {updates: 1000}
eval: {final_episodes: 100}
variants:
  - {name: demos_01, overrides: ["datasets=[{path: outputs/datasets/finetune_block_stacking, generate: {episodes: 50, workers: 2}, permanent: true, max_episodes: 1}]"]}
  - {name: demos_05, overrides: ["datasets=[{path: outputs/datasets/finetune_block_stacking, generate: {episodes: 50, workers: 2}, permanent: true, max_episodes: 5}]"]}
  - {name: demos_10, overrides: ["datasets=[{path: outputs/datasets/finetune_block_stacking, generate: {episodes: 50, workers: 2}, permanent: true, max_episodes: 10}]"]}
  - {name: demos_25, overrides: ["datasets=[{path: outputs/datasets/finetune_block_stacking, generate: {episodes: 50, workers: 2}, permanent: true, max_episodes: 25}]"]}
  - {name: demos_50, overrides: ["datasets=[{path: outputs/datasets/finetune_block_stacking, generate: {episodes: 50, workers: 2}, permanent: true}]"]}
