# Learning from the demonstrations alone on house_building_1: the behaviour cloning of recipes/imitation/house_building_1.yaml
# (equi_unet, 9 SE(2) copies, 1000 updates), then online episodes with no expert: the network acts (sampling from
# its own softmax on a share of steps) and every episode that reaches the goal joins the demonstrations,
# labelled with its own actions (self-imitation, the reward's only signal); failed ones are dropped. Held-out
# success after pretraining and every 100 episodes (results/no_expert/README.md).
#   pixelds sweep recipes/no_expert/house_building_1.yaml threads=1 --parallel 2 --out results/no_expert/house_building_1
name: no_expert-house_building_1
task: house_building_1
seed: 0
seeds: [0, 1, 2]
device: cpu
network: {arch: equi_unet}
algo: {name: bc, lr: 3.0e-4, batch_size: 16}
datasets:
  - path: outputs/datasets/finetune_house_building_1
    generate: {episodes: 50, workers: 2}
    permanent: true
augment: {copies: 9, per_batch_online: true}
pretrain: {updates: 1000, lr: 1.0e-3}
online:
  episodes: 1000
  workers: 1
  updates_per_step: 0.25
  expert_access: false
  self_imitation: true
  exploration: sample
  eps_start: 0.3          # share of steps drawn from softmax(Q); the rest greedy
  eps_end: 0.1
  eps_episodes: 1000
  lr_end: 1.0e-5
eval: {every: 100, episodes: 50, final_episodes: 100}
checkpoint_every: 100
variants:
  - {name: demos_50, overrides: []}
  - {name: demos_10, overrides: ["datasets=[{path: outputs/datasets/finetune_house_building_1, generate: {episodes: 50, workers: 2}, permanent: true, max_episodes: 10}]"]}
