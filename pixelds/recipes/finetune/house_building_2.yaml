# Pretrain-then-finetune on house_building_2: equi_unet, 9 SE(2) copies of each demonstration, behaviour cloning,
# then 300 online DAgger episodes (the live expert labels every visited state) at a learning rate annealed to 1/10,
# reporting the network that is best on 50 selection seeds (results/finetune/house_building_2.md).
#   pixelds sweep recipes/finetune/house_building_2.yaml threads=1 --parallel 2 --out results/finetune/house_building_2
#   pixelds plot results/finetune/house_building_2 --out results/finetune/house_building_2.png
name: finetune-house_building_2
task: house_building_2
seed: 0
seeds: [0, 1, 2]
device: cpu
network: {arch: equi_unet}
algo: {name: dagger, lr: 3.0e-4, batch_size: 16}
datasets:
  - path: outputs/datasets/finetune_house_building_2
    generate: {episodes: 50, workers: 2}
    permanent: true
augment: {copies: 9}
pretrain: {updates: 1000, algo: bc, lr: 1.0e-3}
online:
  episodes: 300
  workers: 1
  updates_per_step: 0.5
  eps_start: 0.0          # DAgger: the learner's own actions; the expert only labels
  eps_end: 0.0
  eps_episodes: 1
  lr_end: 3.0e-5
eval: {every: 50, episodes: 50, final_episodes: 100, valid_episodes: 50}
checkpoint_every: 50
