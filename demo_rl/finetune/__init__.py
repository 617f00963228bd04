"""PPO fine-tuning (or training from scratch) under a curriculum of maze difficulty."""
