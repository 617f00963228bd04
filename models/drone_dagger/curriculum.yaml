# Default curriculum for the drone (demo-rl finetune --vehicle drone --curriculum pipelines/curricula/drone.yaml).
# Lessons raise obstacle density and start-heading randomisation (the drone ignores its heading, so density does the work).
# completion: measure success_rate | reward, threshold on its exponential moving average (smoothing = weight of
# the past), min_lesson_length in episodes. rehearsal: fraction of episodes replaying an earlier lesson.
rehearsal: 0.1
demotion_threshold: 0.3
lessons:
  - name: sparse
    difficulty: 0.1
    completion: {measure: success_rate, threshold: 0.85, min_lesson_length: 200, smoothing: 0.98}
  - name: light
    difficulty: 0.3
    completion: {measure: success_rate, threshold: 0.85, min_lesson_length: 200, smoothing: 0.98}
  - name: medium
    difficulty: 0.5
    completion: {measure: success_rate, threshold: 0.85, min_lesson_length: 300, smoothing: 0.98}
  - name: dense
    difficulty: 0.7
    completion: {measure: success_rate, threshold: 0.85, min_lesson_length: 300, smoothing: 0.98}
  - name: hard
    serpentine_fraction: 0.2
    difficulty: 0.85
    completion: {measure: success_rate, threshold: 0.85, min_lesson_length: 300, smoothing: 0.98}
  - name: hardest
    serpentine_fraction: 0.2
    difficulty: 1.0
    unexpected_obstacles: 0
    completion: {measure: success_rate, threshold: 0.95, min_lesson_length: 300, smoothing: 0.98}
