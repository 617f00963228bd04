# Fine-tuning a policy that already drives: the last two lessons of models/drone_dagger/curriculum.yaml.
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
