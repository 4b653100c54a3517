# Ablation on house_building_4: behaviour cloning of the same 50 expert episodes (equi_unet with the stage head,
# 2500 updates) with more SE(2) copies, a warm-up, fresh per-batch transforms and the other variants below;
# what each measured: results/ablation/house_building_4.md.
#   pixelds sweep recipes/ablation/house_building_4.yaml threads=1 --seeds 1 --variants copies49 --out results/ablation/house_building_4
name: ablation-house_building_4
task: house_building_4
seed: 0
seeds: [0]
device: cpu
network: {arch: equi_unet, stage_head: true, leak: 0.01}
algo: {name: bc, lr: 1.0e-3, batch_size: 16, stage_weight: 1.0}
datasets:
  - path: outputs/datasets/finetune_house_building_4
    generate: {episodes: 50, workers: 2}
    permanent: true
augment: {copies: 9}
pretrain: {updates: 2500}
eval: {final_episodes: 100}
variants:
  # Arm names are the study's (results/ablation/house_building_4.md); "leaky" arms are the network with the slope
  # it had then (0.01). Its arms on the format-1 network (copies9, copies49, copies49_fresh) run at git tag v0.1.0.
  - {name: copies49_leaky, overrides: [augment.copies=49]}
  - {name: copies49_leaky_warm, overrides: [augment.copies=49, pretrain.warmup=500]}
  - {name: copies49_stage10, overrides: [augment.copies=49, pretrain.warmup=500, algo.stage_weight=10.0]}
  - {name: copies49_leaky_warm_fresh, overrides: [augment.copies=49, pretrain.warmup=500, augment.per_batch=true]}
