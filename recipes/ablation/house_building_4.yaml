# Ablation on house_building_4 (results/ablation/house_building_4.md): behaviour cloning of the same 50 expert
# episodes as recipes/imitation/house_building_4.yaml (equi_unet with the stage head, 2500 updates), with
# 9 or 49 stored SE(2) copies per demonstration episode. The diagnosis found a generalisation gap (the
# brick-or-cube choice is right on 27/30 training scenes and 15/30 held-out ones): more copies test
# whether more scene diversity closes it; copies49_fresh also moves every sampled transition by a fresh
# transform at every update (augment.per_batch); copies49_film applies FiLM after the decoder's ReLUs
# (network.film_after_relu), which seeds 1 and 2 needed: before them, a FiLM shift switched a decoder
# level off within 200 updates and the Q map went flat; copies49_leaky adds leaky activations (slope 0.01),
# which seed 2 needed: its top decoder conv's pre-activations all went negative, flat map, no gradient;
# copies49_leaky_warm also warms the learning rate up over 500 updates (seed 2 then diverged instead);
# copies49_ctx adds a quarter-turn-invariant plain CNN over the heightmap to the global context
# (network.context_cnn): with the bottleneck's 32 numbers alone, the stage head said 9.4 at tau* 10;
# copies49_stage10 weighs the stage head's tau* regression 10x instead; copies49_leaky_warm_fresh is
# copies49_leaky_warm with a fresh transform of every sampled transition at every update.
#   pixelds sweep recipes/ablation/house_building_4.yaml threads=1 --seeds 1 --variants copies49 --out results/ablation/house_building_4
name: ablation-house_building_4
task: house_building_4
seed: 0
seeds: [0]
device: cpu
network: {arch: equi_unet, stage_head: true}
algo: {name: bc, lr: 1.0e-3, batch_size: 16, stage_weight: 1.0}
datasets:
  - path: outputs/datasets/finetune_house_building_4
    generate: {episodes: 50, workers: 2}
    permanent: true
augment: {copies: 9}
pretrain: {updates: 2500}
eval: {final_episodes: 100}
variants:
  - {name: copies9, overrides: [augment.copies=9]}
  - {name: copies49, overrides: [augment.copies=49]}
  - {name: copies49_fresh, overrides: [augment.copies=49, augment.per_batch=true]}
  - {name: copies49_film, overrides: [augment.copies=49, network.film_after_relu=true]}
  - {name: copies49_leaky, overrides: [augment.copies=49, network.film_after_relu=true, network.leaky_relu=0.01]}
  - {name: copies49_leaky_warm, overrides: [augment.copies=49, network.film_after_relu=true, network.leaky_relu=0.01, pretrain.warmup=500]}
  - {name: copies49_stage10, overrides: [augment.copies=49, network.film_after_relu=true, network.leaky_relu=0.01, pretrain.warmup=500, algo.stage_weight=10.0]}
  - {name: copies49_ctx, overrides: [augment.copies=49, network.film_after_relu=true, network.leaky_relu=0.01, pretrain.warmup=500, network.context_cnn=16]}
  - {name: copies49_leaky_warm_fresh, overrides: [augment.copies=49, network.film_after_relu=true, network.leaky_relu=0.01, pretrain.warmup=500, augment.per_batch=true]}
