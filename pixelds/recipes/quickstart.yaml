# The README's main job: 50 expert episodes of block_stacking as a LeRobot dataset, the fast U-Net pretrained
# offline (ADET+Q*), fine-tuned online for 50 episodes with the live expert, evaluated on 100 held-out episodes.
#   bash scripts/quickstart.sh            (or: pixelds train recipes/quickstart.yaml --out runs/quickstart)
name: quickstart
task: block_stacking
seed: 0
device: cpu
network: {arch: unet}
algo:
  name: adet_qstar        # Q* regression + cross-entropy to the expert on expert samples (thesis 3.2.5)
  lr: 3.0e-4
  ce_weight: 1.0
  batch_size: 16
datasets:
  - path: outputs/datasets/quickstart_block_stacking
    generate: {episodes: 50, workers: 2}
pretrain: {updates: 400, lr: 1.0e-3}
online:
  episodes: 50
  workers: 1
  updates_per_step: 0.5
  eps_start: 0.2          # guided exploration: the expert acts with probability eps
  eps_end: 0.0
  eps_episodes: 50
eval: {every: 25, episodes: 20, final_episodes: 100}
checkpoint_every: 25
