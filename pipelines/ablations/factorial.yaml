# A 2^(3-1) fractional factorial (resolution III) over three two-level factors, as the paper's authors did:
#   demo-rl ablate pipelines/ablations/factorial.yaml --out runs/factorial --workers 2
# Main effects on held-out success are reported with t intervals over the seeds.
name: factorial
vehicle: car
seeds: [0, 1, 2]
steps: 300000
curriculum: pipelines/curricula/car.yaml
demos: [demos/car_heuristic_keys.h5]
finetune: {checkpoint_every: 100000}
pretrain: {eval_maps: []}
evaluation: {maps: [A, B, C, D, E], random_maps: 20, difficulty: 0.5, seed: 20000000, curve_every: 50000}
factorial:
  resolution: 3
  factors:
    - {name: bc, low: {}, high: {pretrain: {method: bc}}}
    - {name: curriculum, low: {curriculum: null, difficulty: 0.5}, high: {}}
    - {name: lidar, low: {finetune: {observation: {lidar: false}}}, high: {}}
