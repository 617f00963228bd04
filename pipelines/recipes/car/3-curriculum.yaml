# Car, step 3 of 3: the curriculum of the PPO run,
#   demo-rl finetune ... --config pipelines/recipes/car/3-finetune.yaml \
#     --curriculum pipelines/recipes/car/3-curriculum.yaml
# For a car clone that already drives: the last two lessons of pipelines/curricula/car.yaml, no rehearsal.
# Was models/car_hold3/followups/ppo/curriculum.yaml before the consolidation (git history).
rehearsal: 0.0
demotion_threshold: 0.3
lessons:
  - name: hard
    difficulty: 0.85
    completion: {measure: success_rate, threshold: 0.85, min_lesson_length: 300, smoothing: 0.98}
  - name: hardest
    difficulty: 1.0
    completion: {measure: success_rate, threshold: 0.95, min_lesson_length: 300, smoothing: 0.98}
