# Fine-tuning a car clone that already drives: the last two lessons of pipelines/curricula/car.yaml.
rehearsal: 0.0
demotion_threshold: 0.3
lessons:
  - name: hard
    difficulty: 0.85
    completion: {measure: success_rate, threshold: 0.85, min_lesson_length: 300, smoothing: 0.98}
  - name: hardest
    difficulty: 1.0
    completion: {measure: success_rate, threshold: 0.95, min_lesson_length: 300, smoothing: 0.98}
