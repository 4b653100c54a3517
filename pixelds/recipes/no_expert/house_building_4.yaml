# Learning from the demonstrations alone on house_building_4: the behaviour-cloning pretraining of
# recipes/demos/house_building_4.yaml (equi_unet with the stage head, 49 SE(2) copies, re-layout, 4000 updates)
# with place transitions re-laid out too (relayout_places: the second cube's spacing is where the start failed),
# then online episodes with no expert: the network acts (sampling from its own softmax on a share of steps) and
# every episode that reaches the goal joins the demonstrations, labelled with its own actions (self-imitation,
# the reward's only signal); failed ones are dropped. A moving average of the weights (online.ema) acts and is
# reported, so that the full-rate online steps do not first knock the annealed network off its minimum
# (results/no_expert). Held-out success after pretraining and every 100 episodes.
#   pixelds sweep recipes/no_expert/house_building_4.yaml threads=1 --parallel 2 --out results/no_expert/house_building_4
name: no_expert-house_building_4
task: house_building_4
seed: 0
seeds: [0, 1, 2]
device: cpu
network: {arch: equi_unet, stage_head: true}
algo: {name: bc, lr: 3.0e-4, batch_size: 16, stage_weight: 1.0}
datasets:
  - path: outputs/datasets/finetune_house_building_4
    generate: {episodes: 50, workers: 2}
    permanent: true
augment: {copies: 49, per_batch: true, relayout: 0.5, relayout_places: true}
pretrain: {updates: 4000, lr: 1.0e-3, warmup: 500, lr_end: 1.0e-5}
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
  ema: 0.995              # about the last 200 updates (~65 episodes)
eval: {every: 100, episodes: 50, final_episodes: 100}
checkpoint_every: 100
variants:
  - {name: demos_50, overrides: []}
  - {name: demos_10, overrides: ["datasets=[{path: outputs/datasets/finetune_house_building_4, generate: {episodes: 50, workers: 2}, permanent: true, max_episodes: 10}]"]}
  - {name: demos_05, overrides: [&demos_05 "datasets=[{path: outputs/datasets/finetune_house_building_4, generate: {episodes: 50, workers: 2}, permanent: true, max_episodes: 5}]"]}
  # The issue's 1,500-episode budget from 5, both schedules stretched to it.
  - {name: demos_05_long, overrides: [*demos_05, online.episodes=1500, online.eps_episodes=1500]}
