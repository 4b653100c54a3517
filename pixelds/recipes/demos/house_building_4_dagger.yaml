# The live expert for comparison with recipes/no_expert/house_building_4.yaml: the same behaviour-cloning
# pretraining on 1, 5 or 10 demonstrations (place transitions re-laid out too), the same online budget and
# evaluation schedule, but DAgger online: the network acts and the expert labels every state it visits (a
# step that lowered tau* by one keeps its own action: the expert would often name another optimal one). How
# many online episodes (and expert queries) each start needs to reach 90% (results/no_expert/README.md).
# From one demonstration it gets 1,500 online episodes: the run before keep_optimal_actions was still at 50%
# after 1,000.
#   pixelds sweep recipes/demos/house_building_4_dagger.yaml threads=1 --parallel 2 --out results/no_expert/house_building_4_dagger
name: dagger-house_building_4
task: house_building_4
seed: 0
seeds: [0, 1, 2]
device: cpu
network: {arch: equi_unet, stage_head: true}
algo: {name: dagger, lr: 3.0e-4, batch_size: 16, stage_weight: 1.0}
datasets:
  - path: outputs/datasets/finetune_house_building_4
    generate: {episodes: 50, workers: 2}
    permanent: true
augment: {copies: 49, per_batch: true, relayout: 0.5, relayout_places: true}
pretrain: {updates: 4000, algo: bc, lr: 1.0e-3, warmup: 500, lr_end: 1.0e-5}
online:
  episodes: 1000
  workers: 1
  updates_per_step: 0.25
  eps_start: 0.0          # DAgger: the learner's own actions; the expert only labels
  eps_end: 0.0
  eps_episodes: 1
  keep_optimal_actions: true  # a visited state's own action is its label where it lowered tau* by one
  lr_end: 1.0e-5
eval: {every: 100, episodes: 50, final_episodes: 100}
checkpoint_every: 100
variants:
  - {name: demos_10, overrides: ["datasets=[{path: outputs/datasets/finetune_house_building_4, generate: {episodes: 50, workers: 2}, permanent: true, max_episodes: 10}]"]}
  - {name: demos_05, overrides: ["datasets=[{path: outputs/datasets/finetune_house_building_4, generate: {episodes: 50, workers: 2}, permanent: true, max_episodes: 5}]"]}
  - {name: demos_01, overrides: ["datasets=[{path: outputs/datasets/finetune_house_building_4, generate: {episodes: 50, workers: 2}, permanent: true, max_episodes: 1}]", online.episodes=1500]}
