# Drone, step 2 of 2: the curriculum of the PPO run,
#   demo-rl finetune ... --config pipelines/recipes/drone/2-finetune.yaml \
#     --curriculum pipelines/recipes/drone/2-curriculum.yaml
# For a policy that already drives: the last two lessons of pipelines/curricula/drone.yaml with a fifth of the
# maps serpentines, no rehearsal.
# Was models/drone_kl/curriculum.yaml before the consolidation (git history).
rehearsal: 0.0
demotion_threshold: 0.3
lessons:
  - name: hard
    serpentine_fraction: 0.2
    difficulty: 0.85
    completion: {measure: success_rate, threshold: 0.85, min_lesson_length: 300, smoothing: 0.98}
  - name: hardest
    serpentine_fraction: 0.2
    difficulty: 1.0
    completion: {measure: success_rate, threshold: 0.95, min_lesson_length: 300, smoothing: 0.98}
